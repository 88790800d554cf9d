"""Time-varying LQR along a reference trajectory (discrete Riccati recursion on the exact RK4 discretisation)."""

from __future__ import annotations

import numpy as np

from models.errors import SolverError

__all__ = ["closed_loop_rollout", "riccati_gains"]


def riccati_gains(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, Qf: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Backward discrete Riccati recursion.

    ``P_N = Qf``; ``K_k = (R + B_k^T P_{k+1} B_k)^-1 B_k^T P_{k+1} A_k``;
    ``P_k = Q + A_k^T P_{k+1} (A_k - B_k K_k)``.

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
    B : ndarray, shape (N, n, m)
    Q, R, Qf : ndarray, shapes (n, n), (m, m), (n, n)

    Returns
    -------
    K : ndarray, shape (N, m, n)
        Gains of ``u_k = u_ref_k - K_k (x_k - x_ref_k)``.
    P : ndarray, shape (N + 1, n, n)
        Cost-to-go matrices.
    """
    N, n, m = B.shape
    K = np.zeros((N, m, n))
    P = np.zeros((N + 1, n, n))
    P[N] = Qf
    for k in range(N - 1, -1, -1):
        Pk1 = P[k + 1]
        BtP = B[k].T @ Pk1
        try:
            K[k] = np.linalg.solve(R + BtP @ B[k], BtP @ A[k])
        except np.linalg.LinAlgError as exc:
            raise SolverError("the Riccati recursion met a singular matrix", status=f"step {k}") from exc
        Pk = Q + A[k].T @ Pk1 @ (A[k] - B[k] @ K[k])
        P[k] = 0.5 * (Pk + Pk.T)
    if not np.isfinite(P).all():
        raise SolverError("the Riccati recursion diverged", status="non-finite cost-to-go")
    return K, P


def closed_loop_rollout(step, x0: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray, K: np.ndarray,  # type: ignore[no-untyped-def]
                        u_limit: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Roll out ``u_k = u_ref_k - K_k (x_k - x_ref_k)`` (clamped to ``+- u_limit``) from ``x0``.

    ``step(x, u) -> x_next``; ``x_ref`` (N, n), ``u_ref`` (N, m), ``K`` (N, m, n). Returns ``x`` (N+1, n), ``u`` (N, m).
    """
    N = u_ref.shape[0]
    x = np.empty((N + 1, x0.size))
    u = np.empty_like(u_ref, dtype=float)
    x[0] = x0
    for k in range(N):
        u[k] = u_ref[k] - K[k] @ (x[k] - x_ref[k])
        if u_limit is not None:
            u[k] = np.clip(u[k], -u_limit, u_limit)
        x[k + 1] = step(x[k], u[k])
    return x, u
