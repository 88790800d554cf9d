"""The physical limit of the cart-pole swing-up-time score: the earliest grid time from which the tip can stay
in the ball.

The score (`workbench.suites.cartpole.scores.swingup_time`) is the first sample time, on the protocol's 0.05 s grid,
from which every later sample of the 3 s run has the pole tip within 0.1 m of the upright tip. That is not the
time-optimal swing-up to the upright at rest (`workbench.controllers.min_time.cartpole_min_time`, ``T*``): a run may
enter the ball earlier, moving, and stay in it. The limit asked here::

    smallest j   such that some u_0..u_(N-1), |u_k| <= F, gives x_0 = hanging at rest,
                 x_(k+1) = RK4(x_k, u_k, dt)                          (the protocol's plant step, force held)
                 |tip(x_(m i)) - (0, L)| <= 0.1 - margin   for every sample i = j .. N / m

with ``dt`` the protocol's 0.01 s step, ``m = 5`` steps per sample. Each ``j`` is a feasibility problem for
IPOPT (CasADi ``Opti``, direct multiple shooting, a small force-energy objective), solved from the previous
``j``'s solution (and, failing that, from it advanced by one sample), starting at the time-optimal
swing-up's own score and lowering ``j`` until IPOPT finds no feasible point. As for `cartpole_min_time` this
is a local search, not a certificate: the limit found is achieved (its controls, replayed open loop on the
simulator's plant, score it; tested), and no lower ``j`` was found feasible from there.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from workbench.controllers.min_time import cartpole_min_time, cartpole_rhs, sample_solution
from workbench.models.cartpole import CartPoleParameters
from workbench.models.errors import ConfigError

__all__ = ["ScoreLimit", "ScoreLimitConfig", "cartpole_score_limit"]


@dataclass(frozen=True, kw_only=True)
class ScoreLimitConfig:
    """The score's definition and the solver's settings.

    Attributes
    ----------
    dt : float
        Control and plant step [s] (the protocol's 0.01 s; one RK4 step each, the force held).
    horizon : float
        Run length [s] (3 s).
    sample_dt : float
        The score's grid [s] (0.05 s), a multiple of ``dt``.
    threshold : float
        The ball's radius [m] (0.1).
    margin : float
        The constraint is ``threshold - margin`` [m], > 0 (the score's test is strict, and the limit must
        survive the last bits of another machine's arithmetic).
    force_limit : float or None
        Force bound [N]; None: the parameters' ``force_limit``.
    effort_weight : float
        Weight of ``sum(u^2) dt`` in the objective (only regularises a feasibility problem), >= 0.
    max_iter : int
    tol : float
        IPOPT settings.
    """

    dt: float = 0.01
    horizon: float = 3.0
    sample_dt: float = 0.05
    threshold: float = 0.1
    margin: float = 1e-3
    force_limit: float | None = None
    effort_weight: float = 1e-3
    max_iter: int = 3000
    tol: float = 1e-8

    def __post_init__(self) -> None:
        steps, per_sample = self.horizon / self.dt, self.sample_dt / self.dt
        if not (self.dt > 0 and abs(steps - round(steps)) < 1e-9 and abs(per_sample - round(per_sample)) < 1e-9):
            raise ConfigError(f"horizon and sample_dt must be multiples of dt > 0, got {self}")
        if not (0 < self.margin < self.threshold and self.effort_weight >= 0 and self.max_iter >= 1):
            raise ConfigError(f"need 0 < margin < threshold, effort_weight >= 0, max_iter >= 1; got {self}")
        if self.force_limit is not None and not self.force_limit > 0:
            raise ConfigError(f"force_limit must be > 0 or None, got {self.force_limit!r}")

    @property
    def steps(self) -> int:
        return round(self.horizon / self.dt)

    @property
    def per_sample(self) -> int:
        return round(self.sample_dt / self.dt)


@dataclass(frozen=True, kw_only=True)
class ScoreLimit:
    """The lowest score found feasible, and the run that achieves it.

    Attributes
    ----------
    score : float
        Swing-up time [s] on the score's grid.
    t_star : float
        The time-optimal swing-up's ``T*`` [s] to the upright at rest (the starting point of the search).
    t_star_score : float
        That swing-up's own score [s] (where the search began).
    u : ndarray, shape (N,)
        Forces [N], one per ``dt``.
    x : ndarray, shape (N + 1, 4)
        States at ``k dt``.
    attempts : dict
        Sample time [s] -> IPOPT status of each ``j`` tried.
    solve_time : float
        Wall time of all solves [s].
    """

    score: float
    t_star: float
    t_star_score: float
    u: np.ndarray
    x: np.ndarray
    attempts: dict[float, str] = field(default_factory=dict)
    solve_time: float = 0.0


def _rk4_step(rhs: ca.Function, dt: float) -> ca.Function:
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
    k1 = rhs(x, u)
    k2 = rhs(x + dt / 2 * k1, u)
    k3 = rhs(x + dt / 2 * k2, u)
    k4 = rhs(x + dt * k3, u)
    return ca.Function("rk4", [x, u], [x + dt * (k1 + 2 * k2 + 2 * k3 + k4) / 6])


def _warm_start(params: CartPoleParameters, config: ScoreLimitConfig, force: float) -> tuple[Any, np.ndarray,
                                                                                               np.ndarray]:  # fmt: skip
    """The time-optimal swing-up on the ``dt`` grid (its controls held, the upright held after ``T*``)."""
    solution = cartpole_min_time(params)
    t = np.arange(config.steps + 1) * config.dt
    x = sample_solution(solution, cartpole_rhs(params), t)
    h = solution.T / solution.u.shape[0]
    idx = np.minimum((t[:-1] // h).astype(int), solution.u.shape[0] - 1)
    u = np.where(t[:-1] < solution.T, solution.u[idx, 0], 0.0)
    return solution, x, np.clip(u, -force, force)


def _first_in_ball(x: np.ndarray, params: CartPoleParameters, config: ScoreLimitConfig) -> int:
    """The first sample index from which every sample of ``x`` (N + 1, 4) is strictly in the ball."""
    samples = x[:: config.per_sample]
    tip = np.stack([samples[:, 0] + params.L * np.sin(samples[:, 1]), -params.L * np.cos(samples[:, 1])], axis=1)
    inside = np.linalg.norm(tip - np.array([0.0, params.L]), axis=1) < config.threshold
    j = samples.shape[0]
    while j > 0 and inside[j - 1]:
        j -= 1
    return j


def _feasible(step: ca.Function, params: CartPoleParameters, config: ScoreLimitConfig, force: float, j: int,
              x0: np.ndarray, u0: np.ndarray) -> tuple[np.ndarray, np.ndarray] | str:  # fmt: skip
    """Controls and states keeping samples ``j ..`` in the ball, or IPOPT's status when it finds none."""
    n = config.steps
    opti = ca.Opti()
    X, U = opti.variable(4, n + 1), opti.variable(1, n)
    opti.subject_to(X[:, 1:] == step.map(n)(X[:, :-1], U))
    opti.subject_to(X[:, 0] == 0)
    opti.subject_to(opti.bounded(-force, U, force))
    radius = (config.threshold - config.margin) ** 2
    for k in range(j * config.per_sample, n + 1, config.per_sample):
        s, theta = X[0, k], X[1, k]
        opti.subject_to((s + params.L * ca.sin(theta)) ** 2 + (params.L * ca.cos(theta) + params.L) ** 2 <= radius)
    opti.minimize(config.effort_weight * ca.sumsqr(U) * config.dt)
    opti.set_initial(X, x0.T)
    opti.set_initial(U, u0[None, :])
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "sb": "yes", "max_iter": config.max_iter, "tol": config.tol})  # fmt: skip
    try:
        sol = opti.solve()
    except RuntimeError:
        return str(opti.stats().get("return_status", "failed"))
    return np.array(sol.value(X)).reshape(4, n + 1).T, np.array(sol.value(U)).reshape(n)


def cartpole_score_limit(params: CartPoleParameters, config: ScoreLimitConfig | None = None) -> ScoreLimit:
    """The lowest swing-up-time score found feasible for ``params`` (see the module docstring).

    Raises
    ------
    ConfigError
        The time-optimal swing-up does not itself end in the ball (no starting point).
    """
    config = config if config is not None else ScoreLimitConfig()
    force = config.force_limit if config.force_limit is not None else params.force_limit
    step = _rk4_step(cartpole_rhs(params), config.dt)
    began = time.perf_counter()
    solution, x, u = _warm_start(params, config, force)
    j = _first_in_ball(x, params, config)
    if j >= config.steps // config.per_sample + 1:
        raise ConfigError("the time-optimal swing-up does not end in the ball: no starting point for the search")
    start_score = j * config.sample_dt
    attempts: dict[float, str] = {}
    best: tuple[int, np.ndarray, np.ndarray] | None = None
    while j > 0:
        result = _feasible(step, params, config, force, j, x, u)
        if isinstance(result, str):  # second guess: the last run advanced by one sample (it enters earlier)
            m = config.per_sample
            shifted_x = np.concatenate([x[m:], np.repeat(x[-1:], m, axis=0)])
            shifted_x[0] = 0.0
            result = _feasible(step, params, config, force, j, shifted_x, np.concatenate([u[m:], np.zeros(m)]))
        attempts[round(j * config.sample_dt, 10)] = result if isinstance(result, str) else "feasible"
        if isinstance(result, str):
            break
        x, u = result
        best = (j, x, u)
        j -= 1
    if best is None:
        raise ConfigError(f"no feasible run from the time-optimal swing-up's own score {start_score:.2f} s: {attempts}")
    j_best, x_best, u_best = best
    return ScoreLimit(score=round(j_best * config.sample_dt, 10), t_star=float(solution.T),
                      t_star_score=round(start_score, 10), u=u_best, x=x_best, attempts=attempts,
                      solve_time=time.perf_counter() - began)  # fmt: skip
