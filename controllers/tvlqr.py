"""Time-varying LQR along a reference trajectory (discrete Riccati recursion on the exact RK4 discretisation)."""

from __future__ import annotations

import numpy as np

from workbench.models.errors import ConfigError, SolverError

__all__ = ["closed_loop_rollout", "multi_model_riccati_gains", "riccati_gains"]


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


def multi_model_riccati_gains(
    A: np.ndarray, B: np.ndarray, weights: np.ndarray, Q: np.ndarray, R: np.ndarray, Qf: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Backward Riccati recursion of one gain sequence shared by M models, minimising their weighted cost.

    Each model keeps its own cost-to-go under the shared gain; the gain minimises the weighted one-step
    cost ``sum_i w_i (e' K' R K e + e' (A_i - B_i K)' P_i (A_i - B_i K) e)``:
    ``K_k = (R + sum_i w_i B_i' P_i B_i)^-1 sum_i w_i B_i' P_i A_i`` and
    ``P_i,k = Q + K_k' R K_k + (A_i - B_i K_k)' P_i,k+1 (A_i - B_i K_k)``. One model: `riccati_gains`.

    Parameters
    ----------
    A : ndarray, shape (M, N, n, n)
    B : ndarray, shape (M, N, n, m)
    weights : ndarray, shape (M,)
        Non-negative, summing to 1.
    Q, R : ndarray, shapes (n, n), (m, m)
    Qf : ndarray, shape (n, n) or (M, n, n)

    Returns
    -------
    K : ndarray, shape (N, m, n)
        Gains of ``u_k = u_ref_k - K_k (x_k - x_ref_k)``.
    P : ndarray, shape (M, N + 1, n, n)
        Each model's cost-to-go under those gains.
    """
    M, N, n, m = B.shape
    w = np.asarray(weights, dtype=float)
    if w.shape != (M,) or (w < 0).any() or not np.isclose(w.sum(), 1.0):
        raise ConfigError(f"weights must be {M} non-negative numbers summing to 1, got {weights!r}")
    K = np.zeros((N, m, n))
    P = np.zeros((M, N + 1, n, n))
    P[:, N] = Qf
    for k in range(N - 1, -1, -1):
        Pk1 = P[:, k + 1]
        BtP = np.einsum("ian,iab->inb", B[:, k], Pk1)  # (M, m, n)
        H = R + np.einsum("i,inb,ibm->nm", w, BtP, B[:, k])
        G = np.einsum("i,inb,ibc->nc", w, BtP, A[:, k])
        try:
            K[k] = np.linalg.solve(H, G)
        except np.linalg.LinAlgError as exc:
            raise SolverError("the multi-model Riccati recursion met a singular matrix", status=f"step {k}") from exc
        closed = A[:, k] - B[:, k] @ K[k]
        Pk = Q + K[k].T @ R @ K[k] + np.einsum("iba,ibc,icd->iad", closed, Pk1, closed)
        P[:, k] = 0.5 * (Pk + np.swapaxes(Pk, 1, 2))
    if not np.isfinite(P).all():
        raise SolverError("the multi-model Riccati recursion diverged", status="non-finite cost-to-go")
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
