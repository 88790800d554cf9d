"""What every plant family shares: the CasADi functions of a symbolic twin and the numeric rigid-body dynamics.

A family (`workbench.models.double_pendulum`, `workbench.models.cartpole`) writes its equations once:

- `SymbolicTwin`: the expressions ``M(q, p)``, ``h(q, dq, p)`` and ``f(x, u, p)`` on symbolic parameters; this
  class builds the RK4/Euler steps and the cached CasADi functions (``rhs``, ``mass_matrix``, ``bias``,
  ``jacobians``, ``rk4_step``, ``rk4_jacobians``) that the controllers and the compiled simulator use.
- `RigidBodyDynamics`: the numeric face of one parameter set through Pinocchio (``crba``,
  ``nonLinearEffects``); a family adds its friction, its generalised force and any inertia Pinocchio does not
  hold (the double pendulum's rotors). The tests prove both faces agree to 1e-10.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from workbench.models.expressions import rk4_expr

__all__ = ["RigidBodyDynamics", "SymbolicTwin"]


class SymbolicTwin(ABC):
    """The CasADi face of a plant family: expressions of symbols ``x`` (nx), ``u`` (nu), ``p`` (n_params).

    Subclasses set the widths and the functions' name prefix and write `mass_matrix_expr`, `bias_expr` and
    `rhs_expr`; the parameters stay symbolic inputs, so a batch can have one model per rollout.
    """

    nx: int = 4
    nu: int = 1
    n_params: int = 0
    #: Prefix of the CasADi functions' names (``""``: ``rhs``, ``M``, ...; ``"cartpole_"``: ``cartpole_rhs``, ...).
    prefix: str = ""

    @abstractmethod
    def mass_matrix_expr(self, q: Any, p: Any) -> ca.SX:
        """``M(q)``, shape (2, 2)."""

    @abstractmethod
    def bias_expr(self, q: Any, dq: Any, p: Any) -> ca.SX:
        """``h(q, dq)``: Coriolis, centrifugal and gravity terms, shape (2,)."""

    @abstractmethod
    def rhs_expr(self, x: Any, u: Any, p: Any) -> ca.SX:
        """The state derivative ``[dq, ddq]``, shape (nx,)."""

    def rk4_expr(self, x: Any, u: Any, p: Any, dt: Any) -> ca.SX:
        """One classic RK4 step of length ``dt`` [s] with ``u`` held."""
        return rk4_expr(self.rhs_expr, x, u, p, dt)

    def euler_expr(self, x: Any, u: Any, p: Any, dt: Any) -> ca.SX:
        """One explicit Euler step."""
        return x + dt * self.rhs_expr(x, u, p)

    # -- functions ---------------------------------------------------------------------------------------------
    @cached_property
    def _sym(self) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        return ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu), ca.SX.sym("p", self.n_params), ca.SX.sym("dt")

    def _function(self, name: str, inputs: list[Any], outputs: list[Any], names_in: list[str],
                  names_out: list[str]) -> ca.Function:  # fmt: skip
        return ca.Function(self.prefix + name, inputs, outputs, names_in, names_out)

    @cached_property
    def rhs(self) -> ca.Function:
        """``f(x (nx), u (nu), p) -> dx (nx)``."""
        x, u, p, _ = self._sym
        return self._function("rhs", [x, u, p], [self.rhs_expr(x, u, p)], ["x", "u", "p"], ["dx"])

    @cached_property
    def mass_matrix(self) -> ca.Function:
        """``M(q (2), p) -> (2, 2)``."""
        q, p = ca.SX.sym("q", 2), self._sym[2]
        return self._function("M", [q, p], [self.mass_matrix_expr(q, p)], ["q", "p"], ["M"])

    @cached_property
    def bias(self) -> ca.Function:
        """``h(q (2), dq (2), p) -> (2,)``."""
        q, dq, p = ca.SX.sym("q", 2), ca.SX.sym("dq", 2), self._sym[2]
        return self._function("bias", [q, dq, p], [self.bias_expr(q, dq, p)], ["q", "dq", "p"], ["h"])

    @cached_property
    def jacobians(self) -> ca.Function:
        """Continuous linearisation ``(x, u, p) -> (A = df/dx (nx, nx), B = df/du (nx, nu))``."""
        x, u, p, _ = self._sym
        f = self.rhs_expr(x, u, p)
        return self._function("jacobians", [x, u, p], [ca.jacobian(f, x), ca.jacobian(f, u)], ["x", "u", "p"],
                              ["A", "B"])  # fmt: skip

    @cached_property
    def rk4_step(self) -> ca.Function:
        """``(x, u, p, dt) -> x_next``: one RK4 step."""
        x, u, p, dt = self._sym
        return self._function("rk4", [x, u, p, dt], [self.rk4_expr(x, u, p, dt)], ["x", "u", "p", "dt"], ["xn"])

    @cached_property
    def rk4_jacobians(self) -> ca.Function:
        """Exact Jacobians of the RK4 step: ``(x, u, p, dt) -> (Ad (nx, nx), Bd (nx, nu))``."""
        x, u, p, dt = self._sym
        xn = self.rk4_expr(x, u, p, dt)
        return self._function("rk4_jac", [x, u, p, dt], [ca.jacobian(xn, x), ca.jacobian(xn, u)],
                              ["x", "u", "p", "dt"], ["Ad", "Bd"])  # fmt: skip


class RigidBodyDynamics(ABC):
    """Numeric dynamics of one parameter set through Pinocchio: ``M(q) ddq + h(q, dq) + F(dq) = tau(u)``.

    Subclasses build ``self.model`` and ``self.data`` and write `friction` and `generalised_force`; an inertia
    Pinocchio does not hold (rotors) goes into ``self.extra_inertia`` (shape (2, 2), or None).
    """

    model: pin.Model
    data: Any
    extra_inertia: np.ndarray | None = None

    @abstractmethod
    def friction(self, dq: np.ndarray) -> np.ndarray:
        """Friction of the joints, shape (2,)."""

    @abstractmethod
    def generalised_force(self, u: Any) -> np.ndarray:
        """The joints' generalised force of the control ``u``, shape (2,)."""

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Mass matrix, shape (2, 2), for ``q`` shape (2,)."""
        M = pin.crba(self.model, self.data, np.asarray(q, dtype=float)).copy()
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        return M if self.extra_inertia is None else M + self.extra_inertia

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity terms ``h(q, dq)``, shape (2,)."""
        return pin.nonLinearEffects(self.model, self.data, np.asarray(q, float), np.asarray(dq, float)).copy()

    def rhs(self, x: np.ndarray, u: Any) -> np.ndarray:
        """State derivative ``[dq, ddq]``, shape (4,), for the state ``x`` shape (4,) and the control ``u``."""
        x = np.asarray(x, dtype=float)
        q, dq = x[:2], x[2:]
        ddq = np.linalg.solve(self.mass_matrix(q), self.generalised_force(u) - self.bias(q, dq) - self.friction(dq))
        return np.concatenate([dq, ddq])

    def energy(self, x: np.ndarray) -> tuple[float, float]:
        """Kinetic and potential energy [J] (the potential's zero is the family's: see its model)."""
        x = np.asarray(x, dtype=float)
        q, dq = x[:2], x[2:]
        kinetic = 0.5 * dq @ self.mass_matrix(q) @ dq
        return float(kinetic), float(pin.computePotentialEnergy(self.model, self.data, q))
