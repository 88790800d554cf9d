"""Iterative LQR (iLQR) on discrete dynamics with exact Jacobians, and the pendulum's discrete dynamics.

The solver is generic (``n`` states, ``m`` inputs): `ilqr` takes a step function and a batched Jacobian
function. `pendulum_dynamics` builds them for the double pendulum from the CasADi twin: the exact RK4 step
of the simulator at ``dt`` with the torque held, only the actuated torque as input, compiled for speed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from workbench.models.double_pendulum.parameters import DoublePendulumParameters
from workbench.models.errors import ConfigError, SolverError
from workbench.models.systems import actuated_joint

__all__ = ["ILQRProblem", "ILQRResult", "PendulumDynamics", "ilqr", "pendulum_dynamics"]

Step = Callable[[np.ndarray, np.ndarray], np.ndarray]
Jacobians = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True, kw_only=True)
class ILQRProblem:
    """Quadratic tracking cost over ``N`` steps.

    ``sum_k 1/2 (x_k - xr_k)^T Q (x_k - xr_k) + 1/2 (u_k - ur_k)^T R (u_k - ur_k)
    + 1/2 (x_N - x_goal)^T Qf (x_N - x_goal)``

    Attributes
    ----------
    x_ref : ndarray, shape (N, n)
    u_ref : ndarray, shape (N, m)
    x_goal : ndarray, shape (n,)
    Q : ndarray, shape (n, n)
    R : ndarray, shape (m, m)
    Qf : ndarray, shape (n, n)
    """

    x_ref: np.ndarray
    u_ref: np.ndarray
    x_goal: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    Qf: np.ndarray

    def cost(self, x: np.ndarray, u: np.ndarray) -> float:
        """Total cost of states ``x`` (N+1, n) and inputs ``u`` (N, m)."""
        dx, du, df = x[:-1] - self.x_ref, u - self.u_ref, x[-1] - self.x_goal
        return float(0.5 * (np.einsum("ki,ij,kj->", dx, self.Q, dx) + np.einsum("ki,ij,kj->", du, self.R, du))
                     + 0.5 * df @ self.Qf @ df)  # fmt: skip


@dataclass(frozen=True)
class ILQRResult:
    """iLQR solution and how the solver stopped.

    Attributes
    ----------
    x : ndarray, shape (N+1, n)
    u : ndarray, shape (N, m)
    K : ndarray, shape (N, m, n)
        Feedback gains of the last backward pass: ``u = u_k + K_k (x - x_k)``.
    cost : float
    iterations : int
        Backward passes run, the one that declared convergence included.
    history : list of float
        Cost of the initial rollout, then after each accepted iteration.
    converged : bool
        False only when ``max_iter`` ran out first.
    reason : str
        Which test stopped the solver: ``"expected decrease"`` (the backward pass predicts a relative decrease
        below ``tol``: the inputs are stationary), ``"rejected step"`` (no line-search step was cheaper and
        the predicted decrease is below ``tol``: what is left is rounding), ``"cost decrease"`` (an accepted
        step's relative decrease is below ``tol``) or ``"max_iter"``.
    """

    x: np.ndarray
    u: np.ndarray
    K: np.ndarray
    cost: float
    iterations: int
    history: list[float] = field(default_factory=list)
    converged: bool = True
    reason: str = "expected decrease"


def _rollout(step: Step, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
    x = np.empty((u.shape[0] + 1, x0.size))
    x[0] = x0
    for k in range(u.shape[0]):
        x[k + 1] = step(x[k], u[k])
    return x


@dataclass(frozen=True)
class _Direction:
    """A backward pass: the step ``u + alpha k + K dx`` and its predicted cost change.

    The quadratic model predicts ``alpha * dV1 + alpha**2 * dV2`` (both from the regularised gains).
    """

    k: np.ndarray
    K: np.ndarray
    dV1: float
    dV2: float

    def expected_decrease(self, alpha: float = 1.0) -> float:
        return -(alpha * self.dV1 + alpha**2 * self.dV2)


def _backward_pass(
    problem: ILQRProblem, x: np.ndarray, u: np.ndarray, A: np.ndarray, B: np.ndarray, mu: float
) -> _Direction | None:
    """Riccati recursion around ``(x, u)`` with ``Q_uu + mu I``; None where that is not positive definite."""
    N, m = u.shape
    n = x.shape[1]
    Vx = problem.Qf @ (x[-1] - problem.x_goal)
    Vxx = problem.Qf.copy()
    k = np.zeros((N, m))
    K = np.zeros((N, m, n))
    dV1 = dV2 = 0.0
    for i in range(N - 1, -1, -1):
        Qx = problem.Q @ (x[i] - problem.x_ref[i]) + A[i].T @ Vx
        Qu = problem.R @ (u[i] - problem.u_ref[i]) + B[i].T @ Vx
        Qxx = problem.Q + A[i].T @ Vxx @ A[i]
        Qux = B[i].T @ Vxx @ A[i]
        Quu = problem.R + B[i].T @ Vxx @ B[i]
        try:
            L = np.linalg.cholesky(Quu + mu * np.eye(m))
        except np.linalg.LinAlgError:
            return None
        k[i] = -np.linalg.solve(L.T, np.linalg.solve(L, Qu))
        K[i] = -np.linalg.solve(L.T, np.linalg.solve(L, Qux))
        dV1 += float(k[i] @ Qu)
        dV2 += 0.5 * float(k[i] @ Quu @ k[i])
        Vx = Qx + K[i].T @ Quu @ k[i] + K[i].T @ Qu + Qux.T @ k[i]
        Vxx = Qxx + K[i].T @ Quu @ K[i] + K[i].T @ Qux + Qux.T @ K[i]
        Vxx = 0.5 * (Vxx + Vxx.T)
    return _Direction(k=k, K=K, dV1=dV1, dV2=dV2)


def _line_search(
    step: Step,
    problem: ILQRProblem,
    x: np.ndarray,
    u: np.ndarray,
    cost: float,
    direction: _Direction,
    u_limit: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The first of the backtracking steps whose closed-loop rollout is cheaper than ``cost``, or None."""
    N = u.shape[0]
    for alpha in (1.0, 0.5, 0.25, 0.1, 0.05, 0.01):
        xn = np.empty_like(x)
        un = np.empty_like(u)
        xn[0] = x[0]
        for i in range(N):
            un[i] = u[i] + alpha * direction.k[i] + direction.K[i] @ (xn[i] - x[i])
            if u_limit is not None:
                un[i] = np.clip(un[i], -u_limit, u_limit)
            xn[i + 1] = step(xn[i], un[i])
        new_cost = problem.cost(xn, un)
        if np.isfinite(new_cost) and new_cost < cost:
            return xn, un, new_cost
    return None


def ilqr(
    step: Step,
    jacobians: Jacobians,
    problem: ILQRProblem,
    x0: np.ndarray,
    u_init: np.ndarray,
    *,
    max_iter: int = 100,
    tol: float = 1e-9,
    mu_init: float = 1e-6,
    mu_min: float = 1e-6,
    mu_max: float = 1e10,
    u_limit: np.ndarray | None = None,
) -> ILQRResult:
    """Minimise ``problem`` from ``x0`` (n,) starting with inputs ``u_init`` (N, m).

    Levenberg-Marquardt regularisation ``mu`` of ``Q_uu`` and a backtracking line search on the feed-forward
    step; inputs are clamped to ``+- u_limit`` in the forward pass. Convergence is decided from the backward
    pass's predicted decrease relative to the cost, not from rounding: converged when it is below ``tol``
    with ``mu`` at most ``mu_min`` (the step is the Newton step), when no line-search step is cheaper and it
    is below ``tol`` at any ``mu``, or when an accepted step decreases the cost by less than ``tol``
    (relative). A rejected step multiplies ``mu`` by 10 from at least ``mu_min``, so that it grows from
    ``mu_init=0``; an accepted one divides it by 10 down to ``mu_init``. `ILQRResult.reason` says which test
    stopped the solver.

    Raises
    ------
    SolverError
        The rollout diverges (non-finite cost), or the regularisation passes ``mu_max`` (no descent step, or
        ``Q_uu`` not positive definite).
    """
    x0 = np.asarray(x0, dtype=float)
    u = np.array(u_init, dtype=float)
    if u.ndim != 2 or problem.u_ref.shape != u.shape or problem.x_ref.shape != (u.shape[0], x0.size):
        raise ConfigError(f"shapes do not match: u {u.shape}, u_ref {problem.u_ref.shape}, x_ref {problem.x_ref.shape}")
    if mu_init < 0 or mu_min <= 0 or mu_max < mu_min:
        raise ConfigError(f"need mu_init >= 0 and 0 < mu_min <= mu_max, got {mu_init}, {mu_min}, {mu_max}")
    if u_limit is not None:
        u = np.clip(u, -u_limit, u_limit)
    x = _rollout(step, x0, u)
    cost = problem.cost(x, u)
    if not np.isfinite(cost):
        raise SolverError("the initial rollout diverges", status="non-finite cost")
    mu = mu_init
    history = [cost]
    K = np.zeros((u.shape[0], u.shape[1], x0.size))

    def grow(status: str) -> float:
        grown = max(10 * mu, mu_min)
        if grown > mu_max:
            raise SolverError(f"iLQR {status} at the largest regularisation", status=f"{status}, cost {cost:.6g}")
        return grown

    for it in range(1, max_iter + 1):
        A, B = jacobians(x[:-1], u)
        direction = _backward_pass(problem, x, u, A, B, mu)
        if direction is None:
            mu = grow("backward pass failed (Quu not PD)")
            continue
        K = direction.K
        predicted = direction.expected_decrease() / max(abs(cost), 1e-12)
        if predicted < tol and mu <= mu_min:
            return ILQRResult(x=x, u=u, K=K, cost=cost, iterations=it, history=history, reason="expected decrease")
        found = _line_search(step, problem, x, u, cost, direction, u_limit)
        if found is None:
            if predicted < tol:
                return ILQRResult(x=x, u=u, K=K, cost=cost, iterations=it, history=history, reason="rejected step")
            mu = grow("found no descent step")
            continue
        decrease = (cost - found[2]) / max(abs(cost), 1e-12)
        x, u, cost = found
        history.append(cost)
        mu = max(mu / 10, mu_init)
        if decrease < tol:
            return ILQRResult(x=x, u=u, K=K, cost=cost, iterations=it, history=history, reason="cost decrease")
    return ILQRResult(x=x, u=u, K=K, cost=cost, iterations=max_iter, history=history, converged=False,
                      reason="max_iter")  # fmt: skip


@dataclass(frozen=True)
class PendulumDynamics:
    """Exact RK4 discretisation of the double pendulum with the actuated torque as the only input.

    Attributes
    ----------
    step : callable
        ``(x (4,), u (1,)) -> x_next (4,)``.
    jacobians : callable
        ``(X (N, 4), U (N, 1)) -> (A (N, 4, 4), B (N, 4, 1))``, exact Jacobians of the RK4 step.
    joint : int
        Index of the actuated joint.
    dt : float
    """

    step: Step
    jacobians: Jacobians
    joint: int
    dt: float


def pendulum_dynamics(system: str, params: DoublePendulumParameters, dt: float) -> PendulumDynamics:
    """RK4 step and Jacobians at ``dt`` [s] for ``params`` (see `PendulumDynamics`)."""
    from workbench.models.double_pendulum.symbolic import symbolic_dynamics

    dyn = symbolic_dynamics()
    joint = actuated_joint(system)
    p = params.vector()
    step_f = dyn.rk4_step
    jac_f = dyn.rk4_jacobians

    def full(u: np.ndarray) -> np.ndarray:
        tau = np.zeros((u.shape[0], 2)) if u.ndim == 2 else np.zeros(2)
        tau[..., joint] = u[..., 0]
        return tau

    def step(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.asarray(step_f(x, full(np.atleast_1d(u)), p, dt)).ravel()

    def jacobians(X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        N = X.shape[0]
        mapped = jac_f.map(N)
        Ad, Bd = mapped(X.T, full(U).T, p, dt)
        A = np.asarray(Ad).reshape(4, N, 4).transpose(1, 0, 2)
        B = np.asarray(Bd).reshape(4, N, 2).transpose(1, 0, 2)[:, :, joint : joint + 1]
        return A, B

    return PendulumDynamics(step=step, jacobians=jacobians, joint=joint, dt=dt)
