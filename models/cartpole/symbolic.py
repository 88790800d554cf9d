"""The cart-pole's closed-form CasADi twin (`workbench.models.base.SymbolicTwin`)."""

from __future__ import annotations

from typing import Any

import casadi as ca

from workbench.models.base import SymbolicTwin
from workbench.models.cartpole.parameters import CARTPOLE_PARAMETER_NAMES
from workbench.models.expressions import solve_2x2_expr

__all__ = ["CartPoleSymbolicDynamics", "cartpole_symbolic"]

NX, NU, NP = 4, 1, len(CARTPOLE_PARAMETER_NAMES)


class CartPoleSymbolicDynamics(SymbolicTwin):
    """Closed-form CasADi expressions and functions of the cart-pole (see the module docstring).

    All functions take ``p``, shape (8,), in the order of `CARTPOLE_PARAMETER_NAMES`, so that the parameters
    stay symbolic inputs (a batch can have one model per rollout, as the double pendulum's twin).
    """

    nx, nu, n_params, prefix = NX, NU, NP, "cartpole_"

    # -- expressions ---------------------------------------------------------------------------------------
    @staticmethod
    def mass_matrix_expr(q: Any, p: Any) -> ca.SX:
        """``M(q)``, shape (2, 2)."""
        mc, mp, _, lc, inertia = p[0], p[1], p[2], p[3], p[4]
        coupling = mp * lc * ca.cos(q[1])
        return ca.vertcat(ca.horzcat(mc + mp, coupling), ca.horzcat(coupling, inertia + mp * lc * lc))

    @staticmethod
    def bias_expr(q: Any, dq: Any, p: Any) -> ca.SX:
        """``h(q, dq)``: centrifugal force on the cart and gravity torque on the pole, shape (2,) [N, N m]."""
        mp, lc, g = p[1], p[3], p[7]
        return ca.vertcat(-mp * lc * ca.sin(q[1]) * dq[1] ** 2, mp * g * lc * ca.sin(q[1]))

    @staticmethod
    def friction_expr(dq: Any, p: Any) -> ca.SX:
        """``[bc ds, bp dtheta]``, shape (2,) [N, N m]."""
        return ca.vertcat(p[5] * dq[0], p[6] * dq[1])

    def rhs_expr(self, x: Any, u: Any, p: Any) -> ca.SX:
        """``[dq, M^-1 ([u, 0] - h - F)]``, shape (4,), for the cart force ``u`` (1,) [N]."""
        q, dq = x[:2], x[2:]
        M = self.mass_matrix_expr(q, p)
        rhs = ca.vertcat(u[0], 0) - self.bias_expr(q, dq, p) - self.friction_expr(dq, p)
        return ca.vertcat(dq, solve_2x2_expr(M, rhs))


_DEFAULT: CartPoleSymbolicDynamics | None = None


def cartpole_symbolic() -> CartPoleSymbolicDynamics:
    """The shared `CartPoleSymbolicDynamics` (built once; its functions are cached)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = CartPoleSymbolicDynamics()
    return _DEFAULT
