"""Iterative LQR (iLQR) on discrete dynamics with exact Jacobians, and the pendulum's discrete dynamics.

The solver is generic (``n`` states, ``m`` inputs): `ilqr` takes a step function and a batched Jacobian
function. `pendulum_dynamics` builds them for the double pendulum from the CasADi twin: the exact RK4 step
of the simulator at ``dt`` with the torque held, only the actuated torque as input, compiled for speed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from models.errors import ConfigError, SolverError
from models.parameters import DoublePendulumParameters, actuated_joint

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
    """Converged iLQR solution.

    Attributes
    ----------
    x : ndarray, shape (N+1, n)
    u : ndarray, shape (N, m)
    K : ndarray, shape (N, m, n)
        Feedback gains of the last backward pass: ``u = u_k + K_k (x - x_k)``.
    cost : float
    iterations : int
    history : list of float
        Cost after each accepted iteration.
    """

    x: np.ndarray
    u: np.ndarray
    K: np.ndarray
    cost: float
    iterations: int
    history: list[float] = field(default_factory=list)


def _rollout(step: Step, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
    x = np.empty((u.shape[0] + 1, x0.size))
    x[0] = x0
    for k in range(u.shape[0]):
        x[k + 1] = step(x[k], u[k])
    return x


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
    mu_max: float = 1e10,
    u_limit: np.ndarray | None = None,
) -> ILQRResult:
    """Minimise ``problem`` from ``x0`` (n,) starting with inputs ``u_init`` (N, m).

    Levenberg-Marquardt regularisation of ``Q_uu`` and a backtracking line search on the feed-forward step;
    inputs are clamped to ``+- u_limit`` in the forward pass. Converged when the relative cost decrease of
    an accepted step is below ``tol``.

    Raises
    ------
    SolverError
        The rollout diverges (non-finite cost) or no step decreases the cost at the largest regularisation.
    """
    x0 = np.asarray(x0, dtype=float)
    u = np.array(u_init, dtype=float)
    if u.ndim != 2 or problem.u_ref.shape != u.shape or problem.x_ref.shape != (u.shape[0], x0.size):
        raise ConfigError(f"shapes do not match: u {u.shape}, u_ref {problem.u_ref.shape}, x_ref {problem.x_ref.shape}")
    if u_limit is not None:
        u = np.clip(u, -u_limit, u_limit)
    x = _rollout(step, x0, u)
    cost = problem.cost(x, u)
    if not np.isfinite(cost):
        raise SolverError("the initial rollout diverges", status="non-finite cost")
    N, m = u.shape
    n = x0.size
    mu = mu_init
    history = [cost]
    K = np.zeros((N, m, n))
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is returned
        A, B = jacobians(x[:-1], u)
        Vx = problem.Qf @ (x[-1] - problem.x_goal)
        Vxx = problem.Qf.copy()
        k = np.zeros((N, m))
        K = np.zeros((N, m, n))
        ok = True
        for i in range(N - 1, -1, -1):
            lx = problem.Q @ (x[i] - problem.x_ref[i])
            lu = problem.R @ (u[i] - problem.u_ref[i])
            Qx = lx + A[i].T @ Vx
            Qu = lu + B[i].T @ Vx
            Qxx = problem.Q + A[i].T @ Vxx @ A[i]
            Qux = B[i].T @ Vxx @ A[i]
            Quu = problem.R + B[i].T @ Vxx @ B[i]
            Quu_reg = Quu + mu * np.eye(m)
            try:
                L = np.linalg.cholesky(Quu_reg)
            except np.linalg.LinAlgError:
                ok = False
                break
            k[i] = -np.linalg.solve(L.T, np.linalg.solve(L, Qu))
            K[i] = -np.linalg.solve(L.T, np.linalg.solve(L, Qux))
            Vx = Qx + K[i].T @ Quu @ k[i] + K[i].T @ Qu + Qux.T @ k[i]
            Vxx = Qxx + K[i].T @ Quu @ K[i] + K[i].T @ Qux + Qux.T @ K[i]
            Vxx = 0.5 * (Vxx + Vxx.T)
        if not ok:
            mu *= 10
            if mu > mu_max:
                raise SolverError("iLQR backward pass failed at the largest regularisation", status="Quu not PD")
            continue
        accepted = False
        for alpha in (1.0, 0.5, 0.25, 0.1, 0.05, 0.01):
            xn = np.empty_like(x)
            un = np.empty_like(u)
            xn[0] = x0
            for i in range(N):
                un[i] = u[i] + alpha * k[i] + K[i] @ (xn[i] - x[i])
                if u_limit is not None:
                    un[i] = np.clip(un[i], -u_limit, u_limit)
                xn[i + 1] = step(xn[i], un[i])
            new_cost = problem.cost(xn, un)
            if np.isfinite(new_cost) and new_cost < cost:
                accepted = True
                break
        if not accepted:
            mu *= 10
            if mu > mu_max:
                raise SolverError("iLQR found no descent step", status=f"stalled at cost {cost:.6g}")
            continue
        decrease = (cost - new_cost) / max(abs(cost), 1e-12)
        x, u, cost = xn, un, new_cost
        history.append(cost)
        mu = max(mu / 10, mu_init)
        if decrease < tol:
            break
    return ILQRResult(x=x, u=u, K=K, cost=cost, iterations=it, history=history)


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
    from models.symbolic import symbolic_dynamics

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
