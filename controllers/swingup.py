"""Offline swing-up pipeline: IPOPT collocation, then iLQR on the simulator's exact discrete dynamics.

1. `workbench.controllers.trajopt.optimise_swingup` (Hermite-Simpson collocation, IPOPT) gives a smooth swing-up;
2. a TVLQR closed-loop rollout at the simulation step (2 ms, RK4, torque held) makes it consistent with the
   discrete dynamics;
3. iLQR (`workbench.controllers.ilqr`) polishes it and gives the Riccati feedback gains of its last backward pass.

The result is stored in the official trajectory format (``K`` rows: ``u = u_ref + K (x - x_ref)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.controllers.ilqr import ILQRProblem, ilqr, pendulum_dynamics
from workbench.controllers.lqr import LQRController
from workbench.controllers.trajectory import ReferenceTrajectory
from workbench.controllers.trajopt import SwingUpConfig, optimise_swingup
from workbench.controllers.tvlqr import closed_loop_rollout, riccati_gains
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.errors import SolverError
from workbench.models.systems import check_system

__all__ = ["SwingUpPipelineConfig", "build_reference", "default_trajopt"]

UPRIGHT = np.array([np.pi, 0.0, 0.0, 0.0])


#: The tuned swing-up duration per system [s].
_HORIZON = {"acrobot": 2.0, "pendubot": 2.5}


def default_trajopt(system: str) -> SwingUpConfig:
    """The tuned collocation problem: 2.0 s (acrobot) / 2.5 s (pendubot), 5 Nm."""
    return SwingUpConfig(
        system=system,
        horizon=_HORIZON[check_system(system)],
        torque_limit=5.0,
        R=1.0,
        velocity_weight=1.0,
        rate_weight=1e-2,
    )


@dataclass(frozen=True, kw_only=True)
class SwingUpPipelineConfig:
    """Settings of the offline pipeline (per-step weights; the iLQR costs are multiplied by ``dt``).

    Attributes
    ----------
    system : {"acrobot", "pendubot"}
    trajopt : SwingUpConfig or None
        Collocation problem (None: the tuned defaults, 2.0 s acrobot / 2.5 s pendubot, 5 Nm).
    dt : float
        Step of the discrete dynamics and of the stored trajectory [s] (the simulator's 2 ms).
    rollout_Q, rollout_R : tuple of float
        TVLQR weights of the closed-loop rollout.
    ilqr_Q, ilqr_R : tuple of float
        iLQR tracking weights (the terminal weight is the LQR cost-to-go ``S``).
    torque_margin : float
        Torque bound of rollout and iLQR above the collocation's bound [Nm].
    max_iter : int
        iLQR iterations.
    """

    system: str
    trajopt: SwingUpConfig | None = None
    dt: float = 0.002
    rollout_Q: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0)
    rollout_R: tuple[float] = (1.0,)
    ilqr_Q: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0)
    ilqr_R: tuple[float] = (1.0,)
    torque_margin: float = 0.5
    max_iter: int = 50

    def problem(self) -> SwingUpConfig:
        return self.trajopt if self.trajopt is not None else default_trajopt(self.system)


def build_reference(config: SwingUpPipelineConfig) -> ReferenceTrajectory:
    """Run the pipeline; returns the reference sampled at ``config.dt`` with the iLQR gains.

    Raises
    ------
    SolverError
        IPOPT or iLQR failed, or the polished trajectory does not end near the upright.
    """
    system = config.system
    params = v2_parameters(system)
    problem = config.problem()
    coarse = optimise_swingup(problem, params, sample_dt=config.dt)
    dyn = pendulum_dynamics(system, params, config.dt)
    j = dyn.joint
    n_steps = coarse.t.size - 1
    limit = np.array([problem.torque_limit + config.torque_margin])
    u0 = coarse.u[:n_steps, j : j + 1]
    S = LQRController(params).S
    A, B = dyn.jacobians(coarse.x[:n_steps], u0)
    K, _ = riccati_gains(A, B, np.diag(config.rollout_Q), np.diag(config.rollout_R), S)
    x, u = closed_loop_rollout(dyn.step, np.zeros(4), coarse.x[:n_steps], u0, K, limit)
    cost = ILQRProblem(x_ref=x[:n_steps], u_ref=u, x_goal=UPRIGHT, Q=np.diag(config.ilqr_Q) * config.dt,
                       R=np.diag(config.ilqr_R) * config.dt, Qf=S)  # fmt: skip
    result = ilqr(dyn.step, dyn.jacobians, cost, np.zeros(4), u, u_limit=limit, max_iter=config.max_iter)
    if np.abs(result.x[-1] - UPRIGHT).max() > 0.05:
        raise SolverError("the polished swing-up does not end at the upright", status=f"final state {result.x[-1]}")
    K_full = np.zeros((n_steps, 2, 4))
    K_full[:, j, :] = result.K[:, 0, :]
    u_full = np.zeros((n_steps, 2))
    u_full[:, j] = result.u[:, 0]
    t = np.arange(n_steps) * config.dt
    return ReferenceTrajectory(t=t, x=result.x[:n_steps], u=u_full, K=K_full, k=np.zeros((n_steps, 2)))
