"""The cart-pole's Pinocchio model and its numeric dynamics (`workbench.models.base.RigidBodyDynamics`)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from workbench.models.base import RigidBodyDynamics
from workbench.models.cartpole.parameters import POLE_AXIS, CartPoleParameters

__all__ = ["CartPolePinocchioDynamics", "build_cartpole_model"]

#: Joint range of the pole (``revolute`` with wide limits: a ``continuous`` joint would be a (cos, sin) pair).
_WIDE_LIMIT = 1.0e4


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


class CartPolePinocchioDynamics(RigidBodyDynamics):
    """Numeric cart-pole dynamics of one parameter set through Pinocchio (`workbench.models.base.RigidBodyDynamics`:
    ``crba``, ``nonLinearEffects``), with the viscous friction of the cart and the pole; the potential energy is
    zero with the pole's centre of mass at rail height.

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

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """Viscous friction ``[bc ds, bp dtheta]``, shape (2,) [N, N m]."""
        return self._b * np.asarray(dq, dtype=float)

    def generalised_force(self, u: Any) -> np.ndarray:
        """``[u, 0]``: the cart force ``u`` [N] on the cart, nothing on the pole."""
        return np.array([float(np.asarray(u, dtype=float).reshape(-1)[0]), 0.0])
