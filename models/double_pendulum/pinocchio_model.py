"""Pinocchio model of the double pendulum, built from `workbench.models.double_pendulum.chain.link_chain`, and its URDF.

Pinocchio computes the rigid-body terms (``crba``, ``nonLinearEffects``); the rotor inertia (spec 1.3) and
the friction ``b dq + cf arctan(100 dq)`` are added on top, exactly as in the protocol.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from workbench.models.base import RigidBodyDynamics
from workbench.models.double_pendulum.chain import JOINT_AXIS, link_chain, rotor_inertia_matrix
from workbench.models.double_pendulum.parameters import DoublePendulumParameters

__all__ = ["PinocchioDynamics", "build_pinocchio_model", "to_urdf"]

#: Joint range of the URDF: "revolute" with wide limits, since a "continuous" joint would become a
#: 2-number (cos, sin) joint in Pinocchio.
_WIDE_LIMIT = 1.0e4


def _inertia(mass: float, com: list[float], inertia_com: float) -> pin.Inertia:
    # A thin rod along the link: the same inertia about the joint axis (-y) and about x, none about z.
    rotational = np.diag([inertia_com, inertia_com, 0.0])
    return pin.Inertia(mass, np.asarray(com, dtype=float), rotational)


def build_pinocchio_model(params: DoublePendulumParameters) -> pin.Model:
    """Pinocchio model of the double pendulum with the parameters' masses, lengths, inertias and gravity.

    Friction and rotor inertia are not rigid-body quantities and are left to `PinocchioDynamics`;
    ``effortLimit`` holds the torque limit.
    """
    model = pin.Model()
    model.name = "double_pendulum"
    p = params.vector()
    for link in link_chain(p):
        joint_id = model.addJoint(
            link.parent,
            pin.JointModelRevoluteUnaligned(JOINT_AXIS),
            pin.SE3(np.eye(3), np.asarray(link.placement, dtype=float)),
            link.name,
        )
        model.appendBodyToJoint(joint_id, _inertia(link.mass, link.com, link.inertia_com), pin.SE3.Identity())
    model.effortLimit = np.asarray(params.torque_limit, dtype=float)
    model.lowerPositionLimit = np.full(2, -_WIDE_LIMIT)
    model.upperPositionLimit = np.full(2, _WIDE_LIMIT)
    model.gravity = pin.Motion(np.array([0.0, 0.0, -params.g]), np.zeros(3))
    return model


def to_urdf(params: DoublePendulumParameters) -> str:
    """URDF text of the rigid-body part of the model (the same chain as `build_pinocchio_model`).

    Gravity is Pinocchio's default ``-z``; with ``g != 9.81`` set ``model.gravity`` after loading. Rotor
    inertia and friction have no URDF equivalent and are not exported.
    """
    links = link_chain(params.vector())
    parts = ['<?xml version="1.0"?>', '<robot name="double_pendulum">', '  <link name="base"/>']
    parent_link = "base"
    for i, link in enumerate(links, start=1):
        joint_xyz = " ".join(repr(float(v)) for v in link.placement)
        com_xyz = " ".join(repr(float(v)) for v in link.com)
        ic = repr(float(link.inertia_com))
        effort = repr(params.torque_limit[i - 1])
        parts += [
            f'  <joint name="{link.name}" type="revolute">',
            f'    <parent link="{parent_link}"/>',
            f'    <child link="link{i}"/>',
            f'    <origin xyz="{joint_xyz}" rpy="0 0 0"/>',
            '    <axis xyz="0 -1 0"/>',
            f'    <limit lower="{-_WIDE_LIMIT}" upper="{_WIDE_LIMIT}" effort="{effort}" velocity="1000"/>',
            "  </joint>",
            f'  <link name="link{i}">',
            "    <inertial>",
            f'      <origin xyz="{com_xyz}" rpy="0 0 0"/>',
            f'      <mass value="{float(link.mass)!r}"/>',
            f'      <inertia ixx="{ic}" ixy="0" ixz="0" iyy="{ic}" iyz="0" izz="0"/>',
            "    </inertial>",
            "  </link>",
        ]
        parent_link = f"link{i}"
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


class PinocchioDynamics(RigidBodyDynamics):
    """Numeric dynamics of one parameter set through Pinocchio (`workbench.models.base.RigidBodyDynamics`), with
    the rotor inertia and the friction of spec 1.3.

    Parameters
    ----------
    params : DoublePendulumParameters
        Physical parameters; the torque limit is not applied here (the simulator clips).
    """

    def __init__(self, params: DoublePendulumParameters) -> None:
        self.params = params
        self.model = build_pinocchio_model(params)
        self.data = self.model.createData()
        self.extra_inertia = np.array(rotor_inertia_matrix(params.vector()), dtype=float)
        self._b = np.array([params.b1, params.b2])
        self._cf = np.array([params.cf1, params.cf2])

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """Friction torques ``b dq + cf arctan(100 dq)``, shape (2,) [Nm]."""
        dq = np.asarray(dq, dtype=float)
        return self._b * dq + self._cf * np.arctan(100.0 * dq)

    def generalised_force(self, u: Any) -> np.ndarray:
        """The joint torques ``u``, shape (2,) [Nm] (the actuation selection is the simulator's)."""
        return np.asarray(u, float)
