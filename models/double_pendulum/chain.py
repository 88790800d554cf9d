"""The double pendulum as a kinematic chain of rigid bodies: the one description behind every face.

`link_chain` turns a parameter vector into joints and bodies. `workbench.models.double_pendulum.pinocchio_model`
builds the Pinocchio
model from it (with floats), and `workbench.models.double_pendulum.symbolic` runs a generic recursive Newton-Euler
algorithm over the
Pinocchio model's tree with the same function evaluated on CasADi symbols, so that the physical parameters
stay symbolic inputs. The function only uses ``+ - *`` so that it works for floats and for CasADi expressions.

Frame convention (Pinocchio world): the pendulum swings in the x-z plane, z up, gravity along -z, both
joints rotate about the world's -y axis, so that a positive angle moves a hanging link towards +x (spec
section 1.2: elbow at ``(l1 sin q1, -l1 cos q1)``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["JOINT_AXIS", "LinkSpec", "link_chain", "rotor_inertia_matrix"]

#: Rotation axis of both joints in their own frames.
JOINT_AXIS = np.array([0.0, -1.0, 0.0])


@dataclass(frozen=True)
class LinkSpec:
    """One joint and the body it carries.

    Attributes
    ----------
    name : str
        Joint name (``shoulder`` or ``elbow``).
    parent : int
        Index of the parent joint (0 = the fixed world, Pinocchio numbering).
    placement : vector, shape (3,)
        Position of the joint origin in the parent joint's frame [m] (rotation: identity).
    mass : scalar
        Body mass [kg].
    com : vector, shape (3,)
        Centre of mass in the joint frame [m].
    inertia_com : scalar
        Inertia about the axis through the centre of mass, parallel to the joint axis [kg m^2]
        (the protocol's joint inertia minus ``m r^2``).
    """

    name: str
    parent: int
    placement: Any
    mass: Any
    com: Any
    inertia_com: Any


def link_chain(p: Any) -> tuple[LinkSpec, LinkSpec]:
    """The two links for a parameter vector ``p`` (floats or CasADi symbols, order `PARAMETER_NAMES`)."""
    m1, m2, l1, _l2, r1, r2, inertia1, inertia2 = (p[i] for i in range(8))
    zero = 0.0 * l1  # keeps the type of the entries (float or symbol)
    return (
        LinkSpec("shoulder", 0, [zero, zero, zero], m1, [zero, zero, -r1], inertia1 - m1 * r1 * r1),
        LinkSpec("elbow", 1, [zero, zero, -l1], m2, [zero, zero, -r2], inertia2 - m2 * r2 * r2),
    )


def rotor_inertia_matrix(p: Any) -> list[list[Any]]:
    """Motor rotor contribution to the mass matrix (spec 1.3), shape (2, 2).

    The shoulder rotor spins at ``gr dq1``; the elbow rotor sits on link 1 and spins at ``dq1 - gr dq2``, which
    couples the joints: ``Ir [[gr^2 + 1, -gr], [-gr, gr^2]]``. Pinocchio's armature is diagonal and cannot
    express the coupling, so both faces add this matrix to the rigid-body mass matrix.
    """
    rotor, gear = p[8], p[9]
    return [[rotor * (gear * gear + 1.0), -rotor * gear], [-rotor * gear, rotor * gear * gear]]
