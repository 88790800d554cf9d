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
axis convention of `workbench.models.double_pendulum.chain`) computes ``M`` and ``h`` by its rigid-body algorithms;
the CasADi twin
types
the closed form above on a symbolic parameter vector, and the tests prove both agree to 1e-10.

The package holds one module per face: `parameters`, `pinocchio_model`, `symbolic` (the shared machinery of the
last two is `workbench.models.base`); everything is re-exported here.
"""

from workbench.models.cartpole.parameters import (
    CARTPOLE_PARAMETER_NAMES,
    CartPoleParameters,
    load_cartpole_parameters,
    tip_position,
    upright_tip,
)
from workbench.models.cartpole.pinocchio_model import CartPolePinocchioDynamics, build_cartpole_model
from workbench.models.cartpole.symbolic import CartPoleSymbolicDynamics, cartpole_symbolic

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
