"""Symbolic pieces shared by the plant models' CasADi twins (`workbench.models.double_pendulum.symbolic`,
`workbench.models.cartpole`).

Each builds the same CasADi expression graph, operation for operation, as the code it replaced, so the compiled
plant steps made from it are bit for bit those of before.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca

__all__ = ["rk4_expr", "solve_2x2_expr"]


def rk4_expr(rhs: Callable[[Any, Any, Any], Any], x: Any, u: Any, p: Any, dt: Any) -> Any:
    """One classic RK4 step of length ``dt`` [s] of ``dx/dt = rhs(x, u, p)`` with ``u`` held, shape of ``x``."""
    k1 = rhs(x, u, p)
    k2 = rhs(x + dt / 2 * k1, u, p)
    k3 = rhs(x + dt / 2 * k2, u, p)
    k4 = rhs(x + dt * k3, u, p)
    return x + dt * (k1 + 2 * k2 + 2 * k3 + k4) / 6


def solve_2x2_expr(M: Any, b: Any) -> ca.SX:
    """``M^-1 b`` for a 2x2 ``M`` and ``b`` shape (2,), by Cramer's rule (no symbolic LU), shape (2,)."""
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    return ca.vertcat(M[1, 1] * b[0] - M[0, 1] * b[1], M[0, 0] * b[1] - M[1, 0] * b[0]) / det
