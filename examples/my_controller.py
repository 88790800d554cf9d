"""An example plug-in controller: energy pumping on the pendubot's shoulder, then LQR at the top.

Use it without touching the workbench:

    workbench compare --system pendubot --controller examples/my_controller.py:EnergyShapingLQR
    workbench simulate --system pendubot --controller examples/my_controller.py:EnergyShapingLQR --plot out.png

Any class with ``reset()`` and ``get_control_output(x, t) -> u`` works (``x`` shape (4,) ``[q1, q2, dq1, dq2]``
in rad and rad/s, ``u`` shape (2,) in Nm); add ``reset_batch(n)`` and ``get_control_output_batch(x, t,
index)`` to act on many rollouts at once. The workbench makes one copy per rollout and calls ``reset()``
before each.
"""

from __future__ import annotations

import numpy as np

from controllers.lqr import LQRController
from models.parameters import v2_parameters
from models.symbolic import symbolic_dynamics


class EnergyShapingLQR:
    """Pump energy into the pendubot until it reaches the upright's, damp the elbow, then hand over to LQR.

    Parameters
    ----------
    gain : float
        Energy-pumping gain [Nm s / (J rad)].
    elbow_damping : float
        Shoulder torque per elbow velocity that keeps the second link in line [Nm s/rad].
    switch_cost : float
        Hand over to LQR when the LQR cost-to-go of the wrapped error falls below this.
    """

    def __init__(self, gain: float = 3.0, elbow_damping: float = 0.5, switch_cost: float = 30.0) -> None:
        self.params = v2_parameters("pendubot")
        self.lqr = LQRController(self.params)
        self.gain, self.elbow_damping, self.switch_cost = gain, elbow_damping, switch_cost
        self._energy = symbolic_dynamics().energy
        self._p = self.params.vector()
        kinetic, potential = self._energy(np.array([np.pi, 0.0, 0.0, 0.0]), self._p)
        self._target = float(kinetic) + float(potential)
        self._balancing = False

    def reset(self) -> None:
        self._balancing = False

    def get_control_output(self, x: np.ndarray, t: float) -> np.ndarray:
        y = self.lqr.error(np.asarray(x, dtype=float).reshape(1, 4))
        if self._balancing or float(y[0] @ self.lqr.S @ y[0]) < self.switch_cost:
            self._balancing = True
            return self.lqr.get_control_output(x, t)
        kinetic, potential = self._energy(x, self._p)
        missing = self._target - (float(kinetic) + float(potential))
        u1 = self.gain * missing * np.sign(x[2] if abs(x[2]) > 1e-3 else 1.0) - self.elbow_damping * x[3]
        return np.array([np.clip(u1, -6.0, 6.0), 0.0])
