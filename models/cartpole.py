"""The cart-pole: parameters, Pinocchio model and its closed-form CasADi twin.

Conventions (the house convention of the double pendulum, ``x = 0`` hangs down): state
``x = [s, theta, ds, dtheta]`` in [m, rad, m/s, rad/s]; ``s`` is the cart position along the rail, ``theta`` the
pole angle from the **downward** vertical, so ``x = 0`` hangs at rest and ``theta = pi`` is upright. A positive
angle moves the hanging pole towards ``+s``: the pole tip is at ``(s + L sin theta, -L cos theta)`` relative to
the rail at ``s = 0`` (upright tip ``(0, L)`` when the cart is back at the origin). The input ``u`` is the
horizontal force on the cart [N].

Equations of motion (Lagrange, generalised coordinates ``q = [s, theta]``)::

    M(q) = [[mc + mp,           mp lc cos theta],
            [mp lc cos theta,   Ic + mp lc^2   ]]
    h(q, dq) = [-mp lc sin(theta) dtheta^2,  mp g lc sin(theta)]      (Coriolis/centrifugal and gravity)
    F(dq) = [bc ds, bp dtheta]                                         (viscous friction)
    M ddq + h + F = [u, 0]

The Pinocchio model (prismatic joint along the world ``x``, then a revolute joint about ``-y``, the pendulum's
axis convention of `workbench.models.chain`) computes ``M`` and ``h`` by its rigid-body algorithms; the CasADi twin
types
the closed form above on a symbolic parameter vector, and the tests prove both agree to 1e-10.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from workbench.models.data_files import read_parameter_file
from workbench.models.errors import ConfigError
from workbench.models.expressions import rk4_expr, solve_2x2_expr

__all__ = [
    "CARTPOLE_PARAMETER_NAMES",
    "CartPoleParameters",
    "CartPolePinocchioDynamics",
    "CartPoleSymbolicDynamics",
    "build_cartpole_model",
    "cartpole_symbolic",
    "load_cartpole_parameters",
    "tip_position",
    "upright_tip",
]

#: Order of the parameter vector ``p`` of the symbolic dynamics.
CARTPOLE_PARAMETER_NAMES: tuple[str, ...] = ("mc", "mp", "L", "lc", "Ic", "bc", "bp", "g")
_YAML_KEYS = frozenset(CARTPOLE_PARAMETER_NAMES) | {"force_limit"}
NX, NU, NP = 4, 1, len(CARTPOLE_PARAMETER_NAMES)

#: Joint range of the pole (``revolute`` with wide limits: a ``continuous`` joint would be a (cos, sin) pair).
_WIDE_LIMIT = 1.0e4
#: Rotation axis of the pole joint in its frame (as the double pendulum's joints).
POLE_AXIS = np.array([0.0, -1.0, 0.0])


@dataclass(frozen=True, kw_only=True)
class CartPoleParameters:
    """Immutable physical parameters of a cart-pole.

    Attributes
    ----------
    mc : float
        Cart mass [kg], > 0.
    mp : float
        Pole mass [kg], > 0.
    L : float
        Pole length, pivot to tip [m], > 0 (the tip enters the swing-up score).
    lc : float
        Distance pivot -> pole centre of mass [m], > 0.
    Ic : float
        Pole inertia about its centre of mass, about the pivot axis [kg m^2], >= 0 (a uniform rod: mp L^2 / 12;
        Pinocchio takes inertias about the centre of mass).
    bc : float
        Viscous friction of the cart [N s/m] (force ``-bc ds``).
    bp : float
        Viscous friction of the pole joint [N m s/rad] (torque ``-bp dtheta``).
    g : float
        Gravity [m/s^2], >= 0.
    force_limit : float
        Bound on the cart force [N], > 0.
    """

    mc: float
    mp: float
    L: float
    lc: float
    Ic: float
    bc: float = 0.0
    bp: float = 0.0
    g: float = 9.81
    force_limit: float = 2.5

    def __post_init__(self) -> None:
        for name in (*CARTPOLE_PARAMETER_NAMES, "force_limit"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ConfigError(f"cart-pole parameter {name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("mc", "mp", "L", "lc", "force_limit"):
            if getattr(self, name) <= 0.0:
                raise ConfigError(f"cart-pole parameter {name} must be > 0, got {getattr(self, name)!r}")
        for name in ("Ic", "g"):
            if getattr(self, name) < 0.0:
                raise ConfigError(f"cart-pole parameter {name} must be >= 0, got {getattr(self, name)!r}")

    def vector(self) -> np.ndarray:
        """Parameter vector ``p``, shape (8,), in the order of `CARTPOLE_PARAMETER_NAMES`."""
        return np.array([getattr(self, name) for name in CARTPOLE_PARAMETER_NAMES], dtype=float)

    def replace(self, **changes: object) -> CartPoleParameters:
        """Return a copy with some fields changed (validated like a new instance)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


def load_cartpole_parameters(name_or_path: str | Path = "barto1983_quarter") -> CartPoleParameters:
    """Load cart-pole parameters from a YAML file.

    Parameters
    ----------
    name_or_path : str or Path
        A shipped set (each file names its source): ``"barto1983_quarter"`` (the default, the EvolSAC task's
        plant: Barto, Sutton and Anderson 1983 with the masses divided by 4 and the paper's 2.5 N force bound,
        dynamically identical to the 1983 cart-pole under 10 N) or ``"barto1983"`` (the 1983 values, 1 kg cart,
        0.1 kg pole, half-length 0.5 m, 10 N); or the path of a YAML file with the keys mc, mp, L, lc, Ic, bc,
        bp, g, force_limit.

    Raises
    ------
    DataFormatError
        No such file, not YAML, or missing / unknown keys.
    """
    data = read_parameter_file("cartpole", name_or_path, _YAML_KEYS, "cart-pole parameter file")
    return CartPoleParameters(**data)


def tip_position(x: np.ndarray, L: float) -> np.ndarray:
    """Pole tip ``(s + L sin theta, -L cos theta)`` [m], ``x`` shape (..., 4) -> (..., 2)."""
    x = np.asarray(x, dtype=float)
    return np.stack([x[..., 0] + L * np.sin(x[..., 1]), -L * np.cos(x[..., 1])], axis=-1)


def upright_tip(L: float) -> np.ndarray:
    """Tip position of the upright pole over the rail's origin, ``(0, L)`` [m], shape (2,)."""
    return np.array([0.0, float(L)])


# -- Pinocchio -------------------------------------------------------------------------------------------------
def build_cartpole_model(params: CartPoleParameters) -> pin.Model:
    """Pinocchio model: a prismatic cart joint along world ``x``, a revolute pole joint about ``-y``.

    World frame as the double pendulum's (x-z plane, z up, gravity ``-z``). The cart is a point mass (it does not
    rotate); the pole's inertia is given about its centre of mass at ``(0, 0, -lc)`` in the pole frame, as a thin
    body in the x-z plane (``Ic`` about x and y, 0 about its own axis z). An operational frame ``"tip"`` sits at
    ``(0, 0, -L)`` in the pole frame. Friction is left to `CartPolePinocchioDynamics`; ``effortLimit`` holds
    ``[force_limit, 0]``.
    """
    model = pin.Model()
    model.name = "cartpole"
    cart = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "cart")
    model.appendBodyToJoint(cart, pin.Inertia(params.mc, np.zeros(3), np.zeros((3, 3))), pin.SE3.Identity())
    pole = model.addJoint(cart, pin.JointModelRevoluteUnaligned(POLE_AXIS), pin.SE3.Identity(), "pole")
    rotational = np.diag([params.Ic, params.Ic, 0.0])
    model.appendBodyToJoint(pole, pin.Inertia(params.mp, np.array([0.0, 0.0, -params.lc]), rotational),
                            pin.SE3.Identity())  # fmt: skip
    # the pole tip, the point the swing-up score watches
    model.addFrame(pin.Frame("tip", pole, pin.SE3(np.eye(3), np.array([0.0, 0.0, -params.L])), pin.FrameType.OP_FRAME))
    model.effortLimit = np.array([params.force_limit, 0.0])
    model.lowerPositionLimit = np.full(2, -_WIDE_LIMIT)
    model.upperPositionLimit = np.full(2, _WIDE_LIMIT)
    model.gravity = pin.Motion(np.array([0.0, 0.0, -params.g]), np.zeros(3))
    return model


class CartPolePinocchioDynamics:
    """Numeric cart-pole dynamics of one parameter set through Pinocchio (``crba``, ``nonLinearEffects``).

    Parameters
    ----------
    params : CartPoleParameters
        Physical parameters; the force limit is not applied here.
    """

    def __init__(self, params: CartPoleParameters) -> None:
        self.params = params
        self.model = build_cartpole_model(params)
        self.data = self.model.createData()
        self._b = np.array([params.bc, params.bp])

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Mass matrix, shape (2, 2) [kg, kg m, kg m^2], for ``q = [s, theta]`` shape (2,) [m, rad]."""
        M = pin.crba(self.model, self.data, np.asarray(q, dtype=float)).copy()
        return np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity terms ``h(q, dq)``, shape (2,) [N, N m]."""
        return pin.nonLinearEffects(self.model, self.data, np.asarray(q, float), np.asarray(dq, float)).copy()

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """Viscous friction ``[bc ds, bp dtheta]``, shape (2,) [N, N m]."""
        return self._b * np.asarray(dq, dtype=float)

    def rhs(self, x: np.ndarray, u: float | np.ndarray) -> np.ndarray:
        """State derivative ``[dq, ddq]``, shape (4,), for ``x`` shape (4,) and the cart force ``u`` [N]."""
        x = np.asarray(x, dtype=float)
        q, dq = x[:2], x[2:]
        force = np.array([float(np.asarray(u, dtype=float).reshape(-1)[0]), 0.0])
        ddq = np.linalg.solve(self.mass_matrix(q), force - self.bias(q, dq) - self.friction(dq))
        return np.concatenate([dq, ddq])

    def energy(self, x: np.ndarray) -> tuple[float, float]:
        """Kinetic and potential energy [J] (potential zero with the pole's centre of mass at rail height)."""
        x = np.asarray(x, dtype=float)
        q, dq = x[:2], x[2:]
        kinetic = 0.5 * dq @ self.mass_matrix(q) @ dq
        return float(kinetic), float(pin.computePotentialEnergy(self.model, self.data, q))


# -- CasADi ----------------------------------------------------------------------------------------------------
class CartPoleSymbolicDynamics:
    """Closed-form CasADi expressions and functions of the cart-pole (see the module docstring).

    All functions take ``p``, shape (8,), in the order of `CARTPOLE_PARAMETER_NAMES`, so that the parameters
    stay symbolic inputs (a batch can have one model per rollout, as the double pendulum's twin).
    """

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

    def rk4_expr(self, x: Any, u: Any, p: Any, dt: Any) -> ca.SX:
        """One classic RK4 step of length ``dt`` [s] with the force held."""
        return rk4_expr(self.rhs_expr, x, u, p, dt)

    # -- functions -----------------------------------------------------------------------------------------
    @cached_property
    def _sym(self) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        return ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("p", NP), ca.SX.sym("dt")

    @cached_property
    def rhs(self) -> ca.Function:
        """``f(x (4), u (1), p (8)) -> dx (4)``."""
        x, u, p, _ = self._sym
        return ca.Function("cartpole_rhs", [x, u, p], [self.rhs_expr(x, u, p)], ["x", "u", "p"], ["dx"])

    @cached_property
    def mass_matrix(self) -> ca.Function:
        """``M(q (2), p (8)) -> (2, 2)``."""
        q, p = ca.SX.sym("q", 2), self._sym[2]
        return ca.Function("cartpole_M", [q, p], [self.mass_matrix_expr(q, p)], ["q", "p"], ["M"])

    @cached_property
    def bias(self) -> ca.Function:
        """``h(q (2), dq (2), p (8)) -> (2,)``."""
        q, dq, p = ca.SX.sym("q", 2), ca.SX.sym("dq", 2), self._sym[2]
        return ca.Function("cartpole_bias", [q, dq, p], [self.bias_expr(q, dq, p)], ["q", "dq", "p"], ["h"])

    @cached_property
    def jacobians(self) -> ca.Function:
        """Continuous linearisation ``(x, u, p) -> (A = df/dx (4, 4), B = df/du (4, 1))``."""
        x, u, p, _ = self._sym
        f = self.rhs_expr(x, u, p)
        return ca.Function("cartpole_jacobians", [x, u, p], [ca.jacobian(f, x), ca.jacobian(f, u)],
                           ["x", "u", "p"], ["A", "B"])  # fmt: skip

    @cached_property
    def rk4_step(self) -> ca.Function:
        """``(x (4), u (1), p (8), dt) -> x_next (4)``: one RK4 step."""
        x, u, p, dt = self._sym
        return ca.Function("cartpole_rk4", [x, u, p, dt], [self.rk4_expr(x, u, p, dt)], ["x", "u", "p", "dt"],
                           ["xn"])  # fmt: skip

    @cached_property
    def rk4_jacobians(self) -> ca.Function:
        """Exact Jacobians of the RK4 step: ``(x, u, p, dt) -> (Ad (4, 4), Bd (4, 1))``."""
        x, u, p, dt = self._sym
        xn = self.rk4_expr(x, u, p, dt)
        return ca.Function("cartpole_rk4_jac", [x, u, p, dt], [ca.jacobian(xn, x), ca.jacobian(xn, u)],
                           ["x", "u", "p", "dt"], ["Ad", "Bd"])  # fmt: skip


_DEFAULT: CartPoleSymbolicDynamics | None = None


def cartpole_symbolic() -> CartPoleSymbolicDynamics:
    """The shared `CartPoleSymbolicDynamics` (built once; its functions are cached)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = CartPoleSymbolicDynamics()
    return _DEFAULT
