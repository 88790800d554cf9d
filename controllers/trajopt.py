"""Swing-up trajectory optimisation: direct Hermite-Simpson collocation with IPOPT (CasADi ``Opti``).

From the hanging state to the upright at rest, with the torque limit on the actuated joint, minimising
``integral of (R u^2 + w_dq |dq|^2) dt`` plus a weight on the torque rate. The result is a dense
`ReferenceTrajectory` (states by the collocation's cubic, torques by its quadratic), a starting point that
the iLQR of `workbench.controllers.ilqr` polishes on the exact discrete dynamics of the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from workbench.controllers.trajectory import ReferenceTrajectory
from workbench.models.double_pendulum.parameters import DoublePendulumParameters, v2_parameters
from workbench.models.double_pendulum.symbolic import symbolic_dynamics
from workbench.models.errors import ConfigError, SolverError
from workbench.models.systems import actuated_joint, check_system

__all__ = ["SwingUpConfig", "optimise_swingup"]


@dataclass(frozen=True, kw_only=True)
class SwingUpConfig:
    """A swing-up problem.

    Attributes
    ----------
    system : {"acrobot", "pendubot"}
    torque_limit : float
        Bound on the actuated torque in the optimisation [Nm] (below the plant's 6 Nm leaves room for feedback).
    horizon : float
        Duration of the swing-up [s]; the trajectory ends upright at rest.
    intervals : int
        Collocation intervals.
    R : float
        Weight of ``u^2``.
    velocity_weight : float
        Weight of ``dq1^2 + dq2^2``.
    rate_weight : float
        Weight of the squared torque rate ``(du/dt)^2`` (smoothness).
    max_velocity : float
        Bound on the joint velocities [rad/s].
    max_iter : int
        IPOPT iterations.
    """

    system: str
    torque_limit: float = 5.0
    horizon: float = 2.0
    intervals: int = 200
    R: float = 1.0
    velocity_weight: float = 0.01
    rate_weight: float = 1e-4
    max_velocity: float = 20.0
    max_iter: int = 3000

    def __post_init__(self) -> None:
        check_system(self.system)
        if not (self.torque_limit > 0 and self.horizon > 0 and self.intervals >= 4 and self.R > 0):
            raise ConfigError(f"invalid swing-up problem: {self}")


def _initial_guess(config: SwingUpConfig, t: np.ndarray) -> np.ndarray:
    # a smooth path from hanging to upright with a swing back and forth
    s = t / config.horizon
    q1 = np.pi * (3 * s**2 - 2 * s**3)
    q2 = 0.8 * np.sin(2 * np.pi * s) * (1 - s)
    x = np.zeros((t.size, 4))
    x[:, 0], x[:, 1] = q1, q2
    x[:, 2] = np.gradient(q1, t)
    x[:, 3] = np.gradient(q2, t)
    return x


def optimise_swingup(
    config: SwingUpConfig, params: DoublePendulumParameters | None = None, *, sample_dt: float = 0.001
) -> ReferenceTrajectory:
    """Solve the swing-up and sample the solution every ``sample_dt`` [s].

    Raises
    ------
    SolverError
        IPOPT did not converge (the status is in the error), or the solution violates the dynamics.
    """
    params = params if params is not None else v2_parameters(config.system)
    joint = actuated_joint(config.system)
    dyn = symbolic_dynamics()
    p = params.vector()
    n = config.intervals
    h = config.horizon / n
    opti = ca.Opti()
    X = opti.variable(4, n + 1)
    Xm = opti.variable(4, n)
    U = opti.variable(1, n + 1)
    Um = opti.variable(1, n)

    def f(x: ca.MX, u: ca.MX) -> ca.MX:
        tau: list[Any] = [0, 0]
        tau[joint] = u
        return dyn.rhs(x, ca.vertcat(*tau), p)

    cost: Any = 0
    for k in range(n):
        fk, fk1, fm = f(X[:, k], U[k]), f(X[:, k + 1], U[k + 1]), f(Xm[:, k], Um[k])
        opti.subject_to(X[:, k + 1] - X[:, k] == h / 6 * (fk + 4 * fm + fk1))
        opti.subject_to(Xm[:, k] == (X[:, k] + X[:, k + 1]) / 2 + h / 8 * (fk - fk1))

        def running(x: ca.MX, u: ca.MX) -> ca.MX:
            return config.R * u**2 + config.velocity_weight * ca.sumsqr(x[2:])

        cost += h / 6 * (running(X[:, k], U[k]) + 4 * running(Xm[:, k], Um[k]) + running(X[:, k + 1], U[k + 1]))
        cost += config.rate_weight * ((U[k + 1] - U[k]) / h) ** 2 * h
        # piecewise-linear torque: a free midpoint torque would oscillate between the knots
        opti.subject_to(Um[k] == (U[k] + U[k + 1]) / 2)
    opti.minimize(cost)
    opti.subject_to(X[:, 0] == 0)
    opti.subject_to(X[:, n] == ca.DM([np.pi, 0, 0, 0]))
    opti.subject_to(U[0] == 0)  # start and end without a torque step (smoothness)
    opti.subject_to(U[n] == 0)
    opti.subject_to(opti.bounded(-config.torque_limit, ca.vec(U), config.torque_limit))
    opti.subject_to(opti.bounded(-config.torque_limit, ca.vec(Um), config.torque_limit))
    opti.subject_to(opti.bounded(-config.max_velocity, ca.vec(X[2:, :]), config.max_velocity))
    t = np.linspace(0.0, config.horizon, n + 1)
    guess = _initial_guess(config, t)
    opti.set_initial(X, guess.T)
    opti.set_initial(Xm, ((guess[:-1] + guess[1:]) / 2).T)
    opti.solver(
        "ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": config.max_iter, "tol": 1e-8}
    )
    try:
        sol = opti.solve()
    except RuntimeError as exc:
        status = opti.return_status() if hasattr(opti, "return_status") else str(exc)
        raise SolverError(f"IPOPT did not solve the {config.system} swing-up ({config.horizon} s, "
                          f"{config.torque_limit} Nm)", status=str(status)) from exc  # fmt: skip
    xk, xm = np.array(sol.value(X)).T, np.array(sol.value(Xm)).T
    uk, um = np.atleast_1d(sol.value(U)), np.atleast_1d(sol.value(Um))
    return _sample(config, params, joint, h, xk, xm, uk, um, sample_dt)


def _sample(
    config: SwingUpConfig,
    params: DoublePendulumParameters,
    joint: int,
    h: float,
    xk: np.ndarray,
    xm: np.ndarray,
    uk: np.ndarray,
    um: np.ndarray,
    sample_dt: float,
) -> ReferenceTrajectory:
    """Evaluate the collocation polynomials on a uniform grid (cubic Hermite states, quadratic torques)."""
    n = xk.shape[0] - 1
    rhs = symbolic_dynamics().rhs.map(n + 1)
    tau = np.zeros((n + 1, 2))
    tau[:, joint] = uk
    fk = np.array(rhs(xk.T, tau.T, params.vector())).T
    times = np.arange(0.0, config.horizon + 1e-12, sample_dt)
    k = np.minimum((times / h).astype(int), n - 1)
    s = (times - k * h) / h  # in [0, 1]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    x = h00[:, None] * xk[k] + h10[:, None] * h * fk[k] + h01[:, None] * xk[k + 1] + h11[:, None] * h * fk[k + 1]
    u_act = (2 * (s - 0.5) * (s - 1)) * uk[k] + (-4 * s * (s - 1)) * um[k] + (2 * s * (s - 0.5)) * uk[k + 1]
    u = np.zeros((times.size, 2))
    u[:, joint] = np.clip(u_act, -config.torque_limit, config.torque_limit)
    # the midpoint states must agree with the cubic (a check that the solution satisfies the collocation)
    mid = 0.5 * (xk[:-1] + xk[1:]) + h / 8 * (fk[:-1] - fk[1:])
    if not np.allclose(mid, xm, atol=1e-6):
        raise SolverError("the IPOPT solution does not satisfy the collocation equations", status="inconsistent")
    return ReferenceTrajectory(t=times, x=x, u=u, K=np.zeros((times.size, 2, 4)), k=np.zeros((times.size, 2)))
