"""The limit of the AI Olympics v2 performance score: direct optimisation of the RealAI score with IPOPT.

The score of a 5000-row run (spec 3.1) is ``S = 1 - 1/5 sum_k tanh(pi c_k / n_k)`` over the swing-up time, the
energy, the torque cost, the torque smoothness and the velocity cost. The swing-up time is the grid time
``T[j]`` from which the end effector stays above 0.45 m, a discrete criterion; the other four are smooth
functions of the torques and states (the energy's ``|dq u|`` through slack variables, the smoothness through
its variance). So, as `workbench.controllers.cartpole_score_limit` does for the cart-pole, each ``j`` is one problem::

    minimise     tanh(pi E / 60) + tanh(pi C_u / 20) + tanh(pi sqrt(V_du) / 0.1) + tanh(pi C_dq / 400)
    over         u_0 .. u_(n-1) (the actuated torque), x_0 .. x_n
    subject to   x_0 = 0 (hanging at rest),  x_(k+1) = RK4(x_k, u_k, dt)      (the protocol's plant step)
                 |u_k| <= torque limit,  h(x_k) >= 0.45 m + margin  for k = j .. n,
                 x_n = the upright at rest, u_k = 0 for k >= n                (held to the end of the run)

with ``n = j + settle / dt``: after ``n`` the run sits at the upright equilibrium (its criteria are those of
the first ``n`` steps; the 4999 torque differences of the smoothness include the tail's zeros). Its optimum
plus ``tanh(pi T[j] / 20)`` is the best score with the swing-up at ``T[j]`` (a later or earlier first up
sample only changes the time term). `scan_score_limit` solves it from a start, then moves ``j`` by ``coarse``
grid steps while the score improves and refines around the best with single grid steps, each ``j`` warm
started from its neighbour's solution shifted in time. A solution that is up before its ``j`` is also the
optimum of its own first up sample (feasible there, optimal over a larger set) and is filed under it.

The problem is not convex (IPOPT returns a local optimum, and the number of swings is set by the start), so
the best score found over several starts is an estimate of the limit **from below**. The score the
workbench reports is that of the run replayed through the simulator and scored by `workbench.scores`
(`workbench.suites.v2.score_limit`), not the optimiser's objective.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from workbench.controllers.trajectory import ReferenceTrajectory, read_reference_csv
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.double_pendulum.symbolic import symbolic_dynamics
from workbench.models.errors import ConfigError, DataFormatError
from workbench.models.systems import actuated_joint, check_system

__all__ = [
    "V2_NORMS",
    "FixedTimeSolution",
    "LimitScan",
    "ScoreProblem",
    "V2LimitConfig",
    "first_up_sample",
    "limit_data_dir",
    "pendulum_problem",
    "read_shipped_limit",
    "scan_score_limit",
    "solve_fixed_swingup",
    "solve_fixed_time",
    "upright_target",
]

#: The v2 normalisations (spec 3.1) of the swing-up time [s], energy [J], torque cost [Nm^2 s], torque
#: smoothness [Nm] and velocity cost [rad^2/s] (`workbench.scores.PERFORMANCE_NORMS`, which this package cannot
#: import; a test checks they agree).
V2_NORMS = (20.0, 60.0, 20.0, 0.1, 400.0)


@dataclass(frozen=True, kw_only=True)
class V2LimitConfig:
    """The score's run and the solver's settings.

    Attributes
    ----------
    system : {"acrobot", "pendubot"}
    dt : float
        Plant and control step [s] (the protocol's 0.002 s; one RK4 step each, the torque held).
    rows : int
        Rows of the scored run (5000: the states and torques at ``k dt``, k = 0 .. 4999).
    torque_limit : float
        Bound on the actuated torque [Nm] (the plant's 6 Nm).
    height : float
        Height threshold as a share of ``l1 + l2`` (0.9: 0.45 m).
    margin : float
        The constraint is ``height (l1 + l2) + margin`` [m], > 0 (the score's test is strict, and the replayed
        run differs from the optimiser's by its dynamics tolerance).
    settle : float
        Time after ``T[j]`` within which the run must be at the upright at rest [s] (see the module docstring).
    max_iter : int
    tol : float
        IPOPT settings.
    """

    system: str
    dt: float = 0.002
    rows: int = 5000
    torque_limit: float = 6.0
    height: float = 0.9
    margin: float = 1e-4
    settle: float = 1.0
    max_iter: int = 3000
    tol: float = 1e-10

    def __post_init__(self) -> None:
        check_system(self.system)
        if not (self.dt > 0 and self.rows >= 3 and self.torque_limit > 0 and 0 < self.height < 1):
            raise ConfigError(f"need dt > 0, rows >= 3, torque_limit > 0 and 0 < height < 1; got {self}")
        if not (self.margin > 0 and self.settle > 0 and self.max_iter >= 1 and self.tol > 0):
            raise ConfigError(f"need margin > 0, settle > 0, max_iter >= 1 and tol > 0; got {self}")

    @property
    def settle_steps(self) -> int:
        return max(1, round(self.settle / self.dt))

    def window(self, j: int) -> int:
        """Free steps ``n`` of the problem for the first up sample ``j`` (at most ``rows - 1``)."""
        return min(j + self.settle_steps, self.rows - 1)


@dataclass(frozen=True, kw_only=True)
class FixedTimeSolution:
    """The optimum found for one first up sample ``j``.

    Attributes
    ----------
    j : int
        First sample from which the height constraint holds.
    x : ndarray, shape (rows, 4)
        States at ``k dt`` [rad, rad, rad/s, rad/s] (the upright at rest after the window).
    u : ndarray, shape (rows, 2)
        Torques [Nm] held on ``[k dt, (k + 1) dt)`` (0 on the passive joint and after the window).
    score : float
        The optimiser's value of S (its objective plus the time term ``tanh(pi j dt / 20)``).
    criteria : dict
        The optimiser's energy [J], torque cost [Nm^2 s], smoothness [Nm] and velocity cost [rad^2/s].
    status : str
        IPOPT's return status.
    solve_time : float
        Wall time of the solve [s].
    """

    j: int
    x: np.ndarray
    u: np.ndarray
    score: float
    criteria: dict[str, float]
    status: str
    solve_time: float


@dataclass(frozen=True, kw_only=True)
class LimitScan:
    """A scan over ``j`` from one start.

    Attributes
    ----------
    best : FixedTimeSolution
        The highest optimiser score of the scan.
    attempts : dict
        ``j`` -> the optimiser's score, or IPOPT's status where it found no solution.
    solve_time : float
        Wall time of the scan [s].
    """

    best: FixedTimeSolution
    attempts: dict[int, float | str] = field(default_factory=dict)
    solve_time: float = 0.0


@dataclass(frozen=True, kw_only=True)
class ScoreProblem:
    """The fixed-swing-up-time problem of any plant (the pendulum's: `pendulum_problem`).

    Attributes
    ----------
    step : casadi.Function
        The plant step ``(x (2 nq), u (1)) -> x_next (2 nq)``, state ``[q, dq]``, the actuated control held.
    nq : int
        Positions (the state has ``2 nq`` components, velocities last).
    joint : int
        Index of the actuated position (the energy's ``dq_joint u``).
    height : callable
        Positions (nq, m) (a CasADi matrix) -> heights (1, m) [m].
    up_bound : float
        Lower bound on the height from the first up sample on [m] (threshold plus margin).
    dt : float
        Step [s].
    rows : int
        Rows of the scored run.
    control_limit : float
        Bound on ``|u|``.
    weights, norms : tuple of 5 float
        ``w_k`` and ``n_k`` of the score's time, energy, torque cost, smoothness and velocity cost terms
        (spec 3.1: all weights 1, norms 20, 60, 20, 0.1, 400). A weight of 0 removes the term.
    """

    step: ca.Function
    nq: int
    joint: int
    height: Any
    up_bound: float
    dt: float
    rows: int
    control_limit: float
    weights: tuple[float, float, float, float, float] = (1.0, 1.0, 1.0, 1.0, 1.0)
    norms: tuple[float, float, float, float, float] = V2_NORMS

    def time_term(self, j: int) -> float:
        """``tanh(pi w_t t_j / n_t)`` with ``t_j = j dt``."""
        return math.tanh(math.pi * self.weights[0] * j * self.dt / self.norms[0])


def pendulum_problem(config: V2LimitConfig) -> ScoreProblem:
    """The v2 problem of ``config.system``: one protocol RK4 step on the nominal v2 plant, height of the end
    effector above ``config.height (l1 + l2) + config.margin``."""
    dyn = symbolic_dynamics()
    params = v2_parameters(config.system)
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
    tau = [ca.SX(0), ca.SX(0)]
    joint = actuated_joint(config.system)
    tau[joint] = u
    step = ca.Function("step", [x, u], [dyn.rk4_expr(x, ca.vertcat(*tau), ca.DM(params.vector()), config.dt)])
    l1, l2 = params.l1, params.l2

    def height(q: Any) -> Any:
        return -l1 * ca.cos(q[0, :]) - l2 * ca.cos(q[0, :] + q[1, :])

    return ScoreProblem(step=step, nq=2, joint=joint, height=height,
                        up_bound=config.height * (l1 + l2) + config.margin, dt=config.dt, rows=config.rows,
                        control_limit=config.torque_limit)  # fmt: skip


def upright_target(x_end: np.ndarray) -> np.ndarray:
    """The upright at rest nearest to the angles of ``x_end`` (4,): ``q1`` an odd, ``q2`` an even multiple of pi."""
    q1 = math.pi + 2 * math.pi * round((float(x_end[0]) - math.pi) / (2 * math.pi))
    q2 = 2 * math.pi * round(float(x_end[1]) / (2 * math.pi))
    return np.array([q1, q2, 0.0, 0.0])


def solve_fixed_time(problem: ScoreProblem, j: int, n: int, target: np.ndarray, x_guess: np.ndarray,
                     u_guess: np.ndarray, *, max_iter: int = 3000, tol: float = 1e-10
                     ) -> tuple[np.ndarray, np.ndarray, float, dict[str, float], str] | str:  # fmt: skip
    """Maximise the score over ``n`` free steps with the height bound from sample ``j`` to ``n`` and the state
    ``target`` at ``n`` (held, control 0, to the end of the run); see the module docstring.

    Parameters
    ----------
    problem : ScoreProblem
    j, n : int
        First up sample and free steps, 1 <= j <= n <= rows - 1.
    target : ndarray, shape (2 nq,)
        The state at step ``n`` (an equilibrium with zero control).
    x_guess : ndarray, shape (>= n + 1, 2 nq)
    u_guess : ndarray, shape (>= n,)
        Initial guess of the states and the actuated control at ``k dt``.
    max_iter, tol : IPOPT settings.

    Returns
    -------
    x : ndarray, shape (n + 1, 2 nq)
    u : ndarray, shape (n,)
    score : float
        ``1 - 1/5 sum_k tanh(pi w_k c_k / n_k)`` (the time term at ``t_j = j dt``).
    criteria : dict
        The optimum's energy, torque cost, smoothness and velocity cost.
    status : str
        IPOPT's status. On failure, only the status is returned.
    """
    if not 1 <= j <= n <= problem.rows - 1:
        raise ConfigError(f"need 1 <= j <= n <= {problem.rows - 1}, got j = {j}, n = {n}")
    xg, ug = np.asarray(x_guess, dtype=float), np.asarray(u_guess, dtype=float).ravel()
    nx, joint, dt, diffs = 2 * problem.nq, problem.joint, problem.dt, problem.rows - 1
    if xg.ndim != 2 or xg.shape[1] != nx or xg.shape[0] < n + 1 or ug.shape[0] < n:
        raise ConfigError(f"the guess must cover {n + 1} states of {nx} and {n} controls, got {xg.shape}, {ug.shape}")
    _, w_energy, w_torque, w_smooth, w_velocity = problem.weights
    _, n_energy, n_torque, n_smooth, n_velocity = problem.norms
    opti = ca.Opti()
    X, U, E = opti.variable(nx, n + 1), opti.variable(1, n), opti.variable(1, n)
    energy, torque, variance, velocity = (opti.variable() for _ in range(4))
    opti.subject_to(X[:, 1:] == problem.step.map(n)(X[:, :-1], U))
    opti.subject_to(X[:, 0] == 0)
    opti.subject_to(X[:, n] == ca.DM(np.asarray(target, float)))
    opti.subject_to(opti.bounded(-problem.control_limit, U, problem.control_limit))
    opti.subject_to(problem.height(X[: problem.nq, j:]) >= problem.up_bound)
    work = (X[joint, 1:] - X[joint, :-1]) * U  # |work| through slacks: E >= +-work, E minimised
    opti.subject_to(E >= work)
    opti.subject_to(E >= -work)
    opti.subject_to(energy == ca.sum2(E))
    opti.subject_to(torque == dt * ca.sumsqr(U))
    opti.subject_to(velocity == dt * ca.sumsqr(X[problem.nq :, :n]))
    # the rows - 1 differences: those inside the window, the step to the tail's 0, then zeros; mean -u_0/diffs
    opti.subject_to(variance == (ca.sumsqr(U[1:] - U[:-1]) + U[n - 1] ** 2) / diffs - (U[0] / diffs) ** 2)
    # each weighed criterion kept below n_k / w_k, where tanh (at most tanh(pi) = 0.996) is not flat yet: a
    # saturated term has no gradient left to pull it back (a restriction: every known run has each of its
    # criteria below half its norm)
    opti.subject_to(variance >= 1e-14)
    for criterion, weight, norm in ((energy, w_energy, n_energy), (torque, w_torque, n_torque),
                                (velocity, w_velocity, n_velocity)):  # fmt: skip
        opti.subject_to(criterion >= 0)
        if weight > 0:
            opti.subject_to(criterion <= norm / weight)
    if w_smooth > 0:
        opti.subject_to(variance <= (n_smooth / w_smooth) ** 2)
    objective = (ca.tanh(math.pi * w_energy * energy / n_energy) + ca.tanh(math.pi * w_torque * torque / n_torque)
                 + ca.tanh(math.pi * w_smooth * ca.sqrt(variance) / n_smooth)
                 + ca.tanh(math.pi * w_velocity * velocity / n_velocity))  # fmt: skip
    opti.minimize(objective)
    opti.set_initial(X, xg[: n + 1].T)
    opti.set_initial(U, ug[:n][None, :])
    work0 = np.abs(np.diff(xg[: n + 1, joint]) * ug[:n])
    opti.set_initial(E, work0[None, :] + 1e-4)
    opti.set_initial(energy, float(work0.sum() + 1e-4 * n))
    opti.set_initial(torque, float(dt * np.sum(ug[:n] ** 2)))
    opti.set_initial(velocity, float(dt * np.sum(xg[:n, problem.nq :] ** 2)))
    opti.set_initial(variance, max(float((np.sum(np.diff(ug[:n]) ** 2) + ug[n - 1] ** 2) / diffs), 1e-8))
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "sb": "yes", "max_iter": max_iter, "tol": tol, "constr_viol_tol": 1e-10,
                 "acceptable_tol": 1e-7, "acceptable_iter": 10})  # fmt: skip
    try:
        sol = opti.solve()
    except RuntimeError:
        return str(opti.stats().get("return_status", "failed"))
    x = np.asarray(sol.value(X)).reshape(nx, n + 1).T
    u = np.asarray(sol.value(U)).reshape(n)
    # the energy from the solution's |work| (its slacks sit above it by the barrier's last complementarity gap)
    criteria = {"energy": float(np.sum(np.abs(np.diff(x[:, joint]) * u))), "torque_cost": float(sol.value(torque)),
                "torque_smoothness": math.sqrt(max(float(sol.value(variance)), 0.0)),
                "velocity_cost": float(sol.value(velocity))}  # fmt: skip
    terms = zip(("energy", "torque_cost", "torque_smoothness", "velocity_cost"), problem.weights[1:],
                problem.norms[1:], strict=True)  # fmt: skip
    value = sum(math.tanh(math.pi * weight * criteria[name] / norm) for name, weight, norm in terms)
    score = 1.0 - (value + problem.time_term(j)) / 5.0
    return x, u, score, criteria, str(opti.stats().get("return_status", ""))


def solve_fixed_swingup(config: V2LimitConfig, j: int, x_guess: np.ndarray, u_guess: np.ndarray,
                        problem: ScoreProblem | None = None) -> FixedTimeSolution | str:  # fmt: skip
    """The best score of ``config.system`` with the height held from sample ``j`` on, or IPOPT's status.

    Parameters
    ----------
    config : V2LimitConfig
    j : int
        First up sample, 1 <= j < rows - 1.
    x_guess : ndarray, shape (>= n + 1, 4)
        Initial guess of the states at ``k dt`` (``n = config.window(j)``); its state at ``n`` picks the
        upright (which multiple of 2 pi) the run ends at.
    u_guess : ndarray, shape (>= n,) or (>= n, 2)
        Initial guess of the actuated torque [Nm] (the actuated column of a 2-column array).
    problem : ScoreProblem, optional
        `pendulum_problem` of ``config`` (built when omitted; pass it to reuse it over a scan).
    """
    if not 1 <= j < config.rows - 1:
        raise ConfigError(f"the first up sample must be in 1 .. {config.rows - 2}, got {j}")
    problem = problem if problem is not None else pendulum_problem(config)
    n = config.window(j)
    xg, ug = np.asarray(x_guess, dtype=float), np.asarray(u_guess, dtype=float)
    ug = ug[:, problem.joint] if ug.ndim == 2 else ug
    if xg.shape[0] < n + 1:
        raise ConfigError(f"the guess must cover {n + 1} states, got {xg.shape[0]}")
    target = upright_target(xg[n])
    began = time.perf_counter()
    result = solve_fixed_time(problem, j, n, target, xg, ug, max_iter=config.max_iter, tol=config.tol)
    if isinstance(result, str):
        return result
    xs, us, score, criteria, status = result
    x = np.tile(target, (config.rows, 1))
    x[: n + 1] = xs
    x[0] = 0.0
    u = np.zeros((config.rows, 2))
    u[:n, problem.joint] = us
    return FixedTimeSolution(j=j, x=x, u=u, score=score, criteria=criteria, status=status,
                             solve_time=time.perf_counter() - began)  # fmt: skip


def _shifted(solution: FixedTimeSolution, shift: int) -> tuple[np.ndarray, np.ndarray]:
    """The solution's run moved ``shift`` steps earlier (> 0) or later (< 0), as a guess for ``j - shift``."""
    x, u = solution.x, solution.u
    if shift > 0:
        xs = np.concatenate([x[shift:], np.repeat(x[-1:], shift, axis=0)])
        us = np.concatenate([u[shift:], np.zeros((shift, 2))])
        xs[0] = 0.0
    elif shift < 0:
        xs = np.concatenate([np.zeros((-shift, 4)), x[:shift]])
        us = np.concatenate([np.zeros((-shift, 2)), u[:shift]])
    else:
        xs, us = x, u
    return xs, us


def first_up_sample(config: V2LimitConfig, x: np.ndarray) -> int:
    """The first sample from which every later one of ``x`` (rows, 4) is strictly above the threshold
    (``rows - 1`` if the second-to-last is not: the scorer's convention, `workbench.scores.swingup_time`)."""
    params = v2_parameters(config.system)
    h = -params.l1 * np.cos(x[:, 0]) - params.l2 * np.cos(x[:, 0] + x[:, 1])
    up = h > config.height * (params.l1 + params.l2)
    down = np.flatnonzero(~up[1 : x.shape[0] - 1])
    return int(down[-1]) + 2 if down.size else 1


def _relabelled(config: V2LimitConfig, solution: FixedTimeSolution) -> FixedTimeSolution:
    """The solution under its own first up sample: where it is up before ``j``, it is also the optimum of that
    earlier ``j`` (feasible there, optimal over a larger set), with a smaller time term."""
    j = first_up_sample(config, solution.x)
    if j >= solution.j:
        return solution
    problem_time = math.pi * config.dt / V2_NORMS[0]
    score = solution.score + (math.tanh(problem_time * solution.j) - math.tanh(problem_time * j)) / 5.0
    return replace(solution, j=j, score=score)


def scan_score_limit(config: V2LimitConfig, j_start: int, x_guess: np.ndarray, u_guess: np.ndarray, *,
                     coarse: int = 10, log: Any = None) -> LimitScan:  # fmt: skip
    """The best optimiser score over ``j`` from one start (see the module docstring).

    Parameters
    ----------
    config : V2LimitConfig
    j_start : int
        First up sample of the start (e.g. the guess's own swing-up sample).
    x_guess : ndarray, shape (rows, 4)
    u_guess : ndarray, shape (rows, 2)
        The start: states [rad, rad, rad/s, rad/s] and torques [Nm] at ``k dt``.
    coarse : int
        Grid steps of the coarse scan (>= 1); the refinement then moves one grid step at a time from the
        coarse optimum, each way while the score improves (at most ``coarse - 1`` steps).
    log : callable, optional
        Called with one line per solve.

    Raises
    ------
    ConfigError
        IPOPT finds no solution at ``j_start`` from the start.
    """
    if coarse < 1:
        raise ConfigError(f"coarse must be >= 1, got {coarse}")
    problem = pendulum_problem(config)
    began = time.perf_counter()
    attempts: dict[int, float | str] = {}
    solved: dict[int, FixedTimeSolution] = {}

    def attempt(j: int, guesses: list[tuple[np.ndarray, np.ndarray]]) -> FixedTimeSolution | None:
        if j in attempts:
            return solved.get(j)
        if not 1 <= j < config.rows - 1 - config.settle_steps:
            attempts[j] = "out of range"
            return None
        result: FixedTimeSolution | str = "no guess"
        for x0, u0 in guesses:
            result = solve_fixed_swingup(config, j, x0, u0, problem)
            if not isinstance(result, str):
                break
        if not isinstance(result, str):
            result = _relabelled(config, result)
        attempts[j] = result if isinstance(result, str) else result.score
        if log is not None:
            what = result if isinstance(result, str) else (f"S {result.score:.6f} {result.criteria} "
                                                            f"({result.solve_time:.1f} s)")  # fmt: skip
            log(f"  j {j} (t {j * config.dt:.3f} s): {what}")
        if isinstance(result, str):
            return None
        solved[j] = solved[result.j] = result
        attempts[result.j] = result.score
        return result

    first = attempt(j_start, [(x_guess, u_guess)])
    if first is None:
        raise ConfigError(f"IPOPT found no solution at the start's own swing-up sample {j_start}: {attempts}")
    best = first
    for direction in (-1, 1):  # earlier first, then later while it improves
        current = best
        while True:
            j = current.j + direction * coarse
            nxt = attempt(j, [_shifted(current, -direction * coarse), (current.x, current.u)])
            if nxt is None or nxt.score <= current.score:
                break
            current = nxt
        if current.score > best.score:
            best = current
            if direction == -1:
                break  # moving earlier improved: the optimum is not later
    centre = best
    for direction in (-1, 1):
        current = centre
        for _ in range(coarse - 1):
            j = current.j + direction
            nxt = attempt(j, [_shifted(current, -direction), (current.x, current.u)])
            if nxt is None or nxt.score <= current.score:
                break
            current = nxt
            if nxt.score > best.score:
                best = nxt
    return LimitScan(best=best, attempts=attempts, solve_time=time.perf_counter() - began)


def limit_data_dir() -> Path:
    """The folder of the shipped limit runs (``controllers/data/score_limit``)."""
    with resources.as_file(resources.files("workbench.controllers").joinpath("data").joinpath("score_limit")) as path:
        return Path(path)


def read_shipped_limit(system: str, directory: Path | None = None) -> tuple[ReferenceTrajectory, dict[str, Any]]:
    """The shipped limit run of ``system`` and its sidecar (score, criteria, how it was found).

    The run (`workbench.controllers.trajectory.REFERENCE_COLUMNS`, 5000 rows at 2 ms): the states and applied torques
    of the recorded performance run (`workbench.suites.v2.score_limit`), gains zero.

    Raises
    ------
    DataFormatError
        The files are missing (regenerate them with ``python -m benchmarks.v2_score_limit``).
    """
    system = check_system(system)
    directory = directory if directory is not None else limit_data_dir()
    csv, sidecar = directory / f"{system}_v2_limit.csv.gz", directory / f"{system}_v2_limit.json"
    if not (csv.is_file() and sidecar.is_file()):
        raise DataFormatError(f"{csv}: the shipped limit run is missing; regenerate it with "
                              f"'python -m benchmarks.v2_score_limit --system {system}'")  # fmt: skip
    meta: dict[str, Any] = json.loads(sidecar.read_text())
    return read_reference_csv(csv), meta
