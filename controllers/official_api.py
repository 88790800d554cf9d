"""A compatibility base class for controllers written for the official ``double_pendulum`` API.

A controller written against the official ``AbstractController`` (hooks ``init_()``,
``get_control_output_(x, t)``, ``reset_()``, optional ``save_``/``set_goal``/...) runs in the workbench with
only its import line changed::

    from double_pendulum.controller.abstract_controller import AbstractController   # before
    from workbench import OfficialController as AbstractController                   # after

The method names and the call order are the official ones, without a dependency on the official package:

* before every rollout the workbench calls ``reset()``, which does what the official benchmark does before each
  simulation: the official ``reset()`` (filter arguments, friction and gravity compensation back to their
  defaults, then ``reset_()``), then ``init()`` (the filter and the logs, then ``init_()``). As in the official
  benchmark, compensation set before a rollout is cleared by it: set it in ``init_()`` to keep it.
* every step calls ``get_control_output(x, t)``: the measurement filter (velocity cut, then the filter), the
  controller's ``get_control_output_(y, t)``, plus the friction and the gravity compensation torques; the
  histories ``x_hist``, ``x_filt_hist``, ``u_hist``, ``u_fric_hist`` and ``u_grav_hist`` are kept as there.

Filters: ``None`` (identity) and ``"lowpass"`` (``filter_kwargs={"lowpass_alpha": a}``: ``y = a x + (1 - a)
y_prev`` on every component) are implemented; the official Butterworth and Kalman filters are not (a
`ConfigError` says so). Gravity compensation takes the workbench's `DoublePendulumParameters` as the plant.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from workbench.models.double_pendulum.parameters import DoublePendulumParameters
from workbench.models.errors import ConfigError

__all__ = ["AbstractController"]

_FILTERS = (None, "None", "lowpass")


class AbstractController:
    """Base class with the official ``AbstractController``'s methods (see the module docstring).

    Subclasses implement ``get_control_output_(x, t)`` and, optionally, ``init_()``, ``reset_()`` and
    ``save_(save_dir)``.
    """

    def __init__(self) -> None:
        self.set_filter_args()
        self.set_friction_compensation()
        self.set_gravity_compensation()
        self._clear_histories()

    # -- the hooks a controller overrides ----------------------------------------------------------------------
    def get_control_output_(self, x: np.ndarray, t: float | None = None) -> Any:
        """Torques (2,) [Nm] for the filtered state ``x`` (4,) at time ``t`` [s]; subclasses implement it."""
        raise NotImplementedError(f"{type(self).__name__} must implement get_control_output_(x, t)")

    def init_(self) -> None:
        """Controller-specific initialisation, called by `init` before every rollout."""

    def reset_(self) -> None:
        """Controller-specific reset, called by the official `reset`."""

    def save_(self, save_dir: str) -> None:
        """Save controller-specific parameters (optional)."""

    # -- the official flow -------------------------------------------------------------------------------------
    def reset(self) -> None:
        """The official ``reset()`` then ``init()``: the benchmark's order before each simulation."""
        self.set_filter_args()
        self.set_friction_compensation()
        self.set_gravity_compensation()
        self.reset_()
        self.init()

    def init(self) -> None:
        """Initialise the filter and the histories, then call ``init_()``."""
        self._clear_histories()
        self.init_()

    def get_control_output(self, x: np.ndarray, t: float | None = None) -> np.ndarray:
        """Filter ``x`` (4,), call ``get_control_output_``, add friction and gravity compensation; (2,) [Nm]."""
        self.x_hist.append(x)
        y = self.filter_measurement(x, self.u_hist[-1])
        self.x_filt_hist.append(y)
        u = np.array(self.get_control_output_(y, t), dtype=float)
        u_fric = self.get_friction_torque(y)
        self.u_fric_hist.append(u_fric)
        u_grav = self.get_gravity_torque(y)
        self.u_grav_hist.append(u_grav)
        u = u + u_fric + u_grav
        self.u_hist.append(u)
        return u

    def _clear_histories(self) -> None:
        self._filter_state: np.ndarray | None = None  # the lowpass filter's last output
        self.x_hist: list[Any] = []
        self.x_filt_hist: list[Any] = []
        self.u_hist: list[Any] = [np.zeros(2)]
        self.u_fric_hist: list[Any] = []
        self.u_grav_hist: list[Any] = []

    # -- measurement filter ------------------------------------------------------------------------------------
    def set_filter_args(
        self,
        filt: str | None = None,
        x0: Sequence[float] = (np.pi, 0.0, 0.0, 0.0),
        dt: float = 0.001,
        plant: Any = None,
        simulator: Any = None,
        velocity_cut: float = -1.0,
        filter_kwargs: dict[str, Any] | None = None,
    ) -> None:
        """Choose the measurement filter: ``None`` or ``"lowpass"``; velocities below ``velocity_cut`` [rad/s]
        read as 0 (a cut <= 0 keeps them)."""
        if filt not in _FILTERS:
            raise ConfigError(f"filter {filt!r} is not available in the workbench's compatibility class; "
                              "use None or 'lowpass'")  # fmt: skip
        kwargs = dict(filter_kwargs or {})
        if filt == "lowpass" and not 0.0 < float(kwargs.get("lowpass_alpha", -1.0)) <= 1.0:
            raise ConfigError(
                f"the lowpass filter needs filter_kwargs={{'lowpass_alpha': a}}, 0 < a <= 1, got {kwargs}"
            )
        self.filt, self.filt_x0, self.filt_dt = filt, np.array(x0, dtype=float), dt
        self.filt_plant, self.filt_simulator = plant, simulator
        self.filt_velocity_cut, self.filt_kwargs = velocity_cut, kwargs

    def filter_measurement(self, x: np.ndarray, last_u: np.ndarray) -> np.ndarray:
        """The filtered state (4,) of the measurement ``x`` (4,); ``last_u`` (2,) is the previous command."""
        y = np.array(x, dtype=float)
        if self.filt_velocity_cut > 0.0:
            y[2:] = np.where(np.abs(y[2:]) < self.filt_velocity_cut, 0.0, y[2:])
        if self.filt == "lowpass":
            alpha = float(self.filt_kwargs["lowpass_alpha"])
            previous = self._filter_state
            y = y if previous is None else alpha * y + (1.0 - alpha) * previous
            self._filter_state = y.copy()
        return y

    # -- compensation ------------------------------------------------------------------------------------------
    def set_friction_compensation(
        self, damping: Sequence[float] = (0.0, 0.0), coulomb_fric: Sequence[float] = (0.0, 0.0)
    ) -> None:
        """Compensate ``b dq + cf arctan(100 dq)`` per joint (``damping`` [Nm s/rad], ``coulomb_fric`` [Nm])."""
        self.friction_terms = np.array([coulomb_fric[0], damping[0], coulomb_fric[1], damping[1]], dtype=float)

    def get_friction_torque(self, x: np.ndarray) -> np.ndarray:
        """The friction the plant's model would produce at the velocities of ``x`` (4,); (2,) [Nm]."""
        cf1, b1, cf2, b2 = self.friction_terms
        dq1, dq2 = float(x[2]), float(x[3])
        return np.array([cf1 * np.arctan(100.0 * dq1) + b1 * dq1, cf2 * np.arctan(100.0 * dq2) + b2 * dq2])

    def set_gravity_compensation(self, plant: DoublePendulumParameters | None = None) -> None:
        """Compensate gravity on the actuated joints of ``plant`` (its non-zero torque limits)."""
        if plant is not None and not isinstance(plant, DoublePendulumParameters):
            raise ConfigError(f"gravity compensation takes the workbench's DoublePendulumParameters, got "
                              f"{type(plant).__name__}")  # fmt: skip
        self.grav_plant = plant

    def get_gravity_torque(self, x: np.ndarray) -> np.ndarray:
        """Torques (2,) [Nm] that hold the arms against gravity at the angles of ``x`` (actuated joints only)."""
        p = self.grav_plant
        if p is None:
            return np.zeros(2)
        q1, q2 = float(x[0]), float(x[1])
        elbow = p.g * p.m2 * p.r2 * np.sin(q1 + q2)
        hold = np.array([p.g * (p.m1 * p.r1 + p.m2 * p.l1) * np.sin(q1) + elbow, elbow])
        return hold * (np.array(p.torque_limit) > 0)

    # -- the official API's remaining methods ------------------------------------------------------------------
    def set_parameters(self) -> None:
        """Set controller parameters (optional)."""

    def save(self, save_dir: str) -> None:
        """Save the controller's parameters (``save_``)."""
        self.save_(save_dir)

    def set_start(self, x: Sequence[float]) -> None:
        self.x0 = x

    def set_goal(self, x: Sequence[float]) -> None:
        self.goal = x

    def get_forecast(self) -> tuple[list[Any], list[Any], list[Any]]:
        return [], [], []

    def get_init_trajectory(self) -> tuple[list[Any], list[Any], list[Any]]:
        return [], [], []
