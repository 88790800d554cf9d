"""Minimum-time optimal control: free final time, direct multiple shooting with RK4, IPOPT (CasADi ``Opti``).

The problem, for any dynamics ``dx/dt = f(x, u)``::

    minimise T   over T, x_0..x_N, u_0..u_{N-1}
    subject to   x_{k+1} = RK4^m(x_k, u_k, T / N)       (m RK4 sub-steps of length T / (N m), force held)
                 x_0 = x_start,  x_N = x_goal,  u_lower <= u_k <= u_upper,  x_lower <= x_k <= x_upper,
                 T_min <= T <= T_max

The controls are piecewise constant, so a bang-bang optimum with its switches on the grid is represented
exactly (the double integrator's rest-to-rest move is solved to machine precision with an even N). The same
`solve_min_time` serves any system; `cartpole_min_time` poses the cart-pole swing-up (hanging at rest ->
upright at rest over the rail's origin) from several initial guesses and keeps the fastest.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from workbench.models.cartpole import CartPoleParameters, cartpole_symbolic
from workbench.models.errors import ConfigError, SolverError

__all__ = [
    "CartPoleMinTimeConfig",
    "MinTimeConfig",
    "MinTimeGuess",
    "MinTimeSolution",
    "cartpole_min_time",
    "cartpole_rhs",
    "sample_solution",
    "solve_min_time",
]


@dataclass(frozen=True, kw_only=True)
class MinTimeConfig:
    """Discretisation and solver settings of a minimum-time problem.

    Attributes
    ----------
    intervals : int
        Shooting intervals ``N`` (piecewise-constant controls), >= 2.
    substeps : int
        RK4 steps per interval, >= 1.
    time_bounds : tuple of 2 float
        ``(T_min, T_max)`` [s], 0 < T_min < T_max.
    max_iter : int
        IPOPT iterations.
    tol : float
        IPOPT tolerance.
    """

    intervals: int = 100
    substeps: int = 2
    time_bounds: tuple[float, float] = (0.01, 20.0)
    max_iter: int = 3000
    tol: float = 1e-10

    def __post_init__(self) -> None:
        lo, hi = (float(v) for v in self.time_bounds)
        if not (self.intervals >= 2 and self.substeps >= 1 and 0 < lo < hi and math.isfinite(hi)):
            raise ConfigError(f"invalid minimum-time settings: intervals >= 2, substeps >= 1, 0 < T_min < T_max "
                              f"expected, got {self}")  # fmt: skip
        if self.max_iter < 1 or not self.tol > 0:
            raise ConfigError(f"max_iter must be >= 1 and tol > 0, got {self.max_iter}, {self.tol}")
        object.__setattr__(self, "time_bounds", (lo, hi))


@dataclass(frozen=True, kw_only=True)
class MinTimeGuess:
    """Initial guess of a minimum-time problem.

    Attributes
    ----------
    T : float
        Final time [s].
    x : ndarray, shape (N + 1, nx)
        States on the grid ``t_k = k T / N``.
    u : ndarray, shape (N, nu)
        Controls on each interval.
    """

    T: float
    x: np.ndarray
    u: np.ndarray


@dataclass(frozen=True, kw_only=True)
class MinTimeSolution:
    """A solved minimum-time problem.

    Attributes
    ----------
    T : float
        Optimal final time [s].
    t : ndarray, shape (N + 1,)
        Grid times ``k T / N`` [s].
    x : ndarray, shape (N + 1, nx)
        States at ``t``.
    u : ndarray, shape (N, nu)
        Control held on ``[t_k, t_{k+1})``.
    substeps : int
        RK4 sub-steps per interval the solution satisfies (to reproduce ``x`` from ``u``).
    iterations : int
        IPOPT iterations.
    solve_time : float
        Wall-clock time of the IPOPT call [s].
    status : str
        IPOPT's return status.
    extras : dict
        Problem-specific facts (e.g. which initial guess won).
    """

    T: float
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    substeps: int
    iterations: int
    solve_time: float
    status: str
    extras: dict[str, Any] = field(default_factory=dict)


def _rk4_interval(rhs: ca.Function, nx: int, nu: int, substeps: int) -> ca.Function:
    """``(x, u, h) -> x after `substeps` RK4 steps of length h / substeps`` with ``u`` held."""
    x, u, h = ca.MX.sym("x", nx), ca.MX.sym("u", nu), ca.MX.sym("h")
    dt = h / substeps
    xn = x
    for _ in range(substeps):
        k1 = rhs(xn, u)
        k2 = rhs(xn + dt / 2 * k1, u)
        k3 = rhs(xn + dt / 2 * k2, u)
        k4 = rhs(xn + dt * k3, u)
        xn = xn + dt * (k1 + 2 * k2 + 2 * k3 + k4) / 6
    return ca.Function("interval", [x, u, h], [xn])


def _bounds(value: Sequence[float] | np.ndarray | None, n: int, default: float, name: str) -> np.ndarray:
    if value is None:
        return np.full(n, default)
    arr = np.asarray(value, dtype=float).ravel()
    if arr.shape != (n,) or np.isnan(arr).any():
        raise ConfigError(f"{name} must be {n} numbers (inf allowed), got {value!r}")
    return arr


def solve_min_time(
    rhs: ca.Function,
    x_start: Sequence[float],
    x_goal: Sequence[float],
    *,
    u_lower: Sequence[float],
    u_upper: Sequence[float],
    x_lower: Sequence[float] | None = None,
    x_upper: Sequence[float] | None = None,
    config: MinTimeConfig | None = None,
    guess: MinTimeGuess | None = None,
) -> MinTimeSolution:
    """Solve a rest-to-rest (or any state-to-state) minimum-time problem.

    Parameters
    ----------
    rhs : casadi.Function
        ``f(x (nx), u (nu)) -> dx/dt (nx)`` (parameters already bound).
    x_start, x_goal : sequence of float, shape (nx,)
        Initial and final states.
    u_lower, u_upper : sequence of float, shape (nu,)
        Control bounds.
    x_lower, x_upper : sequence of float, shape (nx,), optional
        State bounds on every grid point (``-inf`` / ``inf`` for none); default unbounded.
    config : MinTimeConfig, optional
    guess : MinTimeGuess, optional
        Initial guess; default: ``T`` at the middle of the (log) time bounds, states interpolated linearly,
        zero controls.

    Returns
    -------
    MinTimeSolution

    Raises
    ------
    ConfigError
        Inconsistent shapes or bounds.
    SolverError
        IPOPT did not converge to a feasible point (the status is in the error).
    """
    config = config if config is not None else MinTimeConfig()
    nx, nu = rhs.size1_in(0), rhs.size1_in(1)
    n = config.intervals
    start, goal = _bounds(x_start, nx, 0.0, "x_start"), _bounds(x_goal, nx, 0.0, "x_goal")
    ulo, uhi = _bounds(u_lower, nu, -np.inf, "u_lower"), _bounds(u_upper, nu, np.inf, "u_upper")
    xlo, xhi = _bounds(x_lower, nx, -np.inf, "x_lower"), _bounds(x_upper, nx, np.inf, "x_upper")
    if not (ulo <= uhi).all() or not (xlo <= xhi).all():
        raise ConfigError(f"lower bounds must not exceed upper bounds: u {ulo} {uhi}, x {xlo} {xhi}")
    if guess is None:
        t_guess = math.sqrt(config.time_bounds[0] * config.time_bounds[1])
        s = np.linspace(0.0, 1.0, n + 1)[:, None]
        guess = MinTimeGuess(T=t_guess, x=(1 - s) * start + s * goal, u=np.zeros((n, nu)))
    if guess.x.shape != (n + 1, nx) or guess.u.shape != (n, nu):
        raise ConfigError(f"guess shapes must be x {(n + 1, nx)} and u {(n, nu)}, got {guess.x.shape}, "
                          f"{guess.u.shape}")  # fmt: skip

    opti = ca.Opti()
    X, U, T = opti.variable(nx, n + 1), opti.variable(nu, n), opti.variable()
    step = _rk4_interval(rhs, nx, nu, config.substeps).map(n)
    opti.subject_to(X[:, 1:] == step(X[:, :-1], U, ca.repmat(T / n, 1, n)))
    opti.subject_to(X[:, 0] == start)
    opti.subject_to(X[:, n] == goal)
    for i in range(nu):
        opti.subject_to(opti.bounded(ulo[i], U[i, :], uhi[i]))
    for i in range(nx):
        if np.isfinite(xlo[i]) or np.isfinite(xhi[i]):
            opti.subject_to(opti.bounded(xlo[i], X[i, :], xhi[i]))
    opti.subject_to(opti.bounded(config.time_bounds[0], T, config.time_bounds[1]))
    opti.minimize(T)
    opti.set_initial(X, guess.x.T)
    opti.set_initial(U, guess.u.T)
    opti.set_initial(T, guess.T)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "sb": "yes", "max_iter": config.max_iter, "tol": config.tol})  # fmt: skip
    began = time.perf_counter()
    try:
        sol = opti.solve()
    except RuntimeError as exc:
        stats = opti.stats()
        raise SolverError("IPOPT did not solve the minimum-time problem", status=str(stats.get("return_status",
                          exc))) from exc  # fmt: skip
    elapsed = time.perf_counter() - began
    stats = sol.stats()
    T_opt = float(sol.value(T))
    x = np.array(sol.value(X), dtype=float).reshape(nx, n + 1).T
    u = np.array(sol.value(U), dtype=float).reshape(nu, n).T
    return MinTimeSolution(
        T=T_opt, t=np.linspace(0.0, T_opt, n + 1), x=x, u=u, substeps=config.substeps,
        iterations=int(stats.get("iter_count", -1)), solve_time=elapsed, status=str(stats["return_status"]),
    )  # fmt: skip


def sample_solution(solution: MinTimeSolution, rhs: ca.Function, times: np.ndarray) -> np.ndarray:
    """States of a solution at arbitrary times, shape (len(times), nx).

    Within ``[0, T]`` the state is integrated from the grid point ``x_k`` before ``t`` with the interval's
    control held, by the same RK4 sub-steps as the solver (a sub-step length of at most ``T / (N m)``), so the
    samples lie on the solution's own discrete trajectory. After ``T`` the final state is held (the goal of a
    rest-to-rest problem is an equilibrium; for another goal the held state is only a convention).

    Parameters
    ----------
    solution : MinTimeSolution
    rhs : casadi.Function
        The dynamics the solution was computed with, ``f(x, u) -> dx/dt``.
    times : ndarray, shape (M,)
        Times [s], >= 0.
    """
    times = np.asarray(times, dtype=float)
    n = solution.u.shape[0]
    h = solution.T / n
    out = np.empty((times.size, solution.x.shape[1]))
    for i, t in enumerate(times):
        if t >= solution.T:
            out[i] = solution.x[-1]
            continue
        k = min(int(t // h), n - 1)
        tau = t - k * h
        x = solution.x[k].copy()
        steps = max(1, math.ceil(solution.substeps * tau / h - 1e-9))
        dt = tau / steps
        u = solution.u[k]
        for _ in range(steps):
            k1 = np.array(rhs(x, u)).ravel()
            k2 = np.array(rhs(x + dt / 2 * k1, u)).ravel()
            k3 = np.array(rhs(x + dt / 2 * k2, u)).ravel()
            k4 = np.array(rhs(x + dt * k3, u)).ravel()
            x = x + dt * (k1 + 2 * k2 + 2 * k3 + k4) / 6
        out[i] = x
    return out


def cartpole_rhs(params: CartPoleParameters) -> ca.Function:
    """The cart-pole's ``f(x (4), u (1)) -> dx/dt (4)`` with ``params`` bound (the CasADi twin)."""
    sym = cartpole_symbolic()
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
    return ca.Function("cartpole_rhs_bound", [x, u], [sym.rhs_expr(x, u, ca.DM(params.vector()))], ["x", "u"],
                       ["dx"])  # fmt: skip


# -- the cart-pole swing-up -----------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class CartPoleMinTimeConfig:
    """The cart-pole's minimum-time swing-up: hanging at rest -> upright at rest over the rail's origin.

    Attributes
    ----------
    force_limit : float or None
        Bound on the cart force [N]; None: the parameters' ``force_limit`` (2.5 N for the EvolSAC task).
    cart_limit : float or None
        Bound on ``|s|`` [m] on the grid points; None (the default): an unbounded rail, as the EvolSAC task
        states no bound.
    solver : MinTimeConfig
        Discretisation and IPOPT settings.
    pumps : tuple of int
        Initial guesses, one solve each: for each ``k`` a pole swing whose amplitude grows linearly to ``pi`` in
        ``k`` half-swings of its natural period, the cart at rest. A minimum-time swing-up can have several
        local minima (how many pumps, which side first), so the fastest converged solve is kept; it is a local
        optimum, not a certificate of the global one. (For the task's plant every guess converges to the same
        ``T``; for the 1983 masses at 2.5 N the guesses below 5 half-swings are locally infeasible.)
    """

    force_limit: float | None = None
    cart_limit: float | None = None
    solver: MinTimeConfig = field(default_factory=lambda: MinTimeConfig(intervals=150, time_bounds=(0.2, 10.0)))
    pumps: tuple[int, ...] = (2, 3, 4, 5)

    def __post_init__(self) -> None:
        if self.force_limit is not None and not self.force_limit > 0:
            raise ConfigError(f"force_limit must be > 0 or None, got {self.force_limit!r}")
        if self.cart_limit is not None and not self.cart_limit > 0:
            raise ConfigError(f"cart_limit must be > 0 or None, got {self.cart_limit!r}")
        if not self.pumps or any(k < 1 for k in self.pumps):
            raise ConfigError(f"pumps must be a non-empty tuple of integers >= 1, got {self.pumps!r}")


def _pump_guess(pumps: int, params: CartPoleParameters, n: int) -> MinTimeGuess:
    """A swing whose amplitude grows to pi in ``pumps`` half-periods of the pole's natural oscillation."""
    omega = math.sqrt(params.mp * params.g * params.lc / (params.Ic + params.mp * params.lc**2))
    T = (pumps * math.pi / omega) * 0.8  # large swings are slower, but the force shortens them
    t = np.linspace(0.0, T, n + 1)
    s = t / T
    # amplitude growing linearly to pi, alternating sides each half swing, ending at +pi
    theta = np.pi * s * np.cos(np.pi * pumps * s) * (-1) ** pumps
    x = np.zeros((n + 1, 4))
    x[:, 1] = theta
    x[:, 3] = np.gradient(theta, t)
    x[[0, -1], 3] = 0.0
    return MinTimeGuess(T=T, x=x, u=np.zeros((n, 1)))


def cartpole_min_time(params: CartPoleParameters, config: CartPoleMinTimeConfig | None = None) -> MinTimeSolution:
    """Time-optimal swing-up of the cart-pole (the physical limit of the EvolSAC swing-up-time score).

    From ``x = 0`` (hanging at rest over the origin) to ``[0, pi, 0, 0]`` (upright at rest over the origin)
    with ``|u| <= force_limit``; one solve per initial guess of `CartPoleMinTimeConfig.pumps`, the fastest
    converged one is returned (``extras``: the winning guess and every guess's ``T`` or failure).

    Raises
    ------
    SolverError
        No initial guess converged.
    """
    config = config if config is not None else CartPoleMinTimeConfig()
    force = config.force_limit if config.force_limit is not None else params.force_limit
    rhs = cartpole_rhs(params)
    cart = config.cart_limit if config.cart_limit is not None else np.inf
    best: MinTimeSolution | None = None
    attempts: dict[int, float | str] = {}
    for pumps in config.pumps:
        guess = _pump_guess(pumps, params, config.solver.intervals)
        try:
            sol = solve_min_time(rhs, [0.0, 0.0, 0.0, 0.0], [0.0, np.pi, 0.0, 0.0], u_lower=[-force], u_upper=[force],
                                 x_lower=[-cart, -np.inf, -np.inf, -np.inf], x_upper=[cart, np.inf, np.inf, np.inf],
                                 config=config.solver, guess=guess)  # fmt: skip
        except SolverError as exc:
            attempts[pumps] = exc.status
            continue
        attempts[pumps] = sol.T
        if best is None or sol.T < best.T:
            best = sol
    if best is None:
        raise SolverError("no initial guess of the cart-pole minimum-time swing-up converged",
                          status="; ".join(f"{k} half-swings: {v}" for k, v in attempts.items()))  # fmt: skip
    winner = min((k for k, v in attempts.items() if isinstance(v, float)), key=lambda k: float(attempts[k]))
    return MinTimeSolution(
        T=best.T, t=best.t, x=best.x, u=best.u, substeps=best.substeps, iterations=best.iterations,
        solve_time=best.solve_time, status=best.status,
        extras={"pumps": winner, "attempts": attempts, "force_limit": force, "cart_limit": config.cart_limit},
    )  # fmt: skip
