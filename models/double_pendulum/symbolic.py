"""Symbolic CasADi twin of the Pinocchio model, with the physical parameters as symbolic inputs.

The equations are not retyped: a generic recursive Newton-Euler algorithm walks the Pinocchio model's tree
(parents, joint axes, placement rotations) and takes the parameter-dependent quantities (placements, masses,
centres of mass, inertias) from `workbench.models.double_pendulum.chain.link_chain` evaluated on CasADi symbols, the
same function the
Pinocchio model is built from. ``M(q)`` comes from the algorithm with unit accelerations, the bias from zero
acceleration; rotor inertia and friction are added as in spec 1.3.

All functions take ``p``, shape (15,), in the order of `workbench.models.double_pendulum.parameters.PARAMETER_NAMES`,
so a batch of
rollouts can have one model each.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from workbench.models.base import SymbolicTwin
from workbench.models.double_pendulum.chain import link_chain, rotor_inertia_matrix
from workbench.models.double_pendulum.parameters import PARAMETER_NAMES, DoublePendulumParameters, load_parameters
from workbench.models.double_pendulum.pinocchio_model import build_pinocchio_model
from workbench.models.expressions import solve_2x2_expr

__all__ = ["SymbolicDynamics", "symbolic_dynamics"]

NX, NU, NP = 4, 2, len(PARAMETER_NAMES)


def _skew(a: Any) -> ca.SX:
    return ca.vertcat(
        ca.horzcat(0, -a[2], a[1]),
        ca.horzcat(a[2], 0, -a[0]),
        ca.horzcat(-a[1], a[0], 0),
    )


def _axis_rotation(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rodrigues' formula: rotation by ``angle`` about the unit vector ``axis``."""
    k = ca.DM(axis)
    return ca.cos(angle) * ca.SX.eye(3) + ca.sin(angle) * _skew(k) + (1 - ca.cos(angle)) * (k @ k.T)


class SymbolicDynamics(SymbolicTwin):
    """CasADi expressions and functions of the double pendulum dynamics.

    Parameters
    ----------
    model : pinocchio.Model, optional
        The Pinocchio model whose tree is walked; by default the one built from model_1.0. Its joints must
        be revolute (``JointModelRevoluteUnaligned``) and its placements must equal ``link_chain`` at the
        parameters it was built from (checked).
    params : DoublePendulumParameters, optional
        The parameters the model was built from (for the consistency check); default model_1.0.
    """

    nx, nu, n_params = NX, NU, NP

    def __init__(self, model: pin.Model | None = None, params: DoublePendulumParameters | None = None) -> None:
        params = params if params is not None else load_parameters("model_1.0")
        model = model if model is not None else build_pinocchio_model(params)
        self._tree = self._read_tree(model, params)

    @staticmethod
    def _read_tree(model: pin.Model, params: DoublePendulumParameters) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """(parent, axis, placement rotation) per joint, after checking the model matches ``link_chain``."""
        if model.njoints != 3:
            raise ValueError(f"expected a two-joint chain, the model has {model.njoints - 1} joints")
        tree = []
        for i, link in enumerate(link_chain(params.vector()), start=1):
            joint = model.joints[i].extract()
            if not hasattr(joint, "axis"):
                raise ValueError(f"joint {i} is {model.joints[i].shortname()}, expected a revolute joint")
            placement = model.jointPlacements[i]
            inertia = model.inertias[i]
            if (
                model.parents[i] != link.parent
                or not np.allclose(placement.translation, np.asarray(link.placement, float), atol=1e-14)
                or not np.isclose(inertia.mass, link.mass, atol=0, rtol=1e-14)
                or not np.allclose(inertia.lever, np.asarray(link.com, float), atol=1e-14)
                or not np.isclose(np.asarray(joint.axis) @ inertia.inertia @ np.asarray(joint.axis), link.inertia_com)
            ):
                raise ValueError(
                    f"joint {i} of the Pinocchio model does not match workbench.models.double_pendulum.chain.link_chain"
                )
            tree.append((int(model.parents[i]), np.asarray(joint.axis, float), np.asarray(placement.rotation)))
        return tree

    # -- expressions ---------------------------------------------------------------------------------------
    def _rnea(self, q: Any, dq: Any, ddq: Any, p: Any, gravity: Any) -> tuple[Any, Any]:
        """Joint torques of the rigid bodies and their potential energy (recursive Newton-Euler)."""
        links = link_chain(p)
        n = len(self._tree)
        # per joint (index 0 = the fixed world): frames, velocities, accelerations, then forces
        rot_world: list[Any] = [ca.SX.eye(3)] + [None] * n
        pos_world: list[Any] = [ca.SX.zeros(3)] + [None] * n
        omega: list[Any] = [ca.SX.zeros(3)] + [None] * n
        alpha: list[Any] = [ca.SX.zeros(3)] + [None] * n
        acc: list[Any] = [ca.vertcat(0, 0, gravity)] + [None] * n  # base acceleration +g replaces gravity forces
        forces: list[Any] = [None] * (n + 1)
        moments: list[Any] = [None] * (n + 1)
        rots: list[Any] = [None] * (n + 1)
        potential: Any = 0
        for i, ((parent, axis, rot0), link) in enumerate(zip(self._tree, links, strict=True), start=1):
            R = ca.DM(rot0) @ _axis_rotation(axis, q[i - 1])  # joint frame i -> parent frame
            t = ca.vertcat(*link.placement)
            a = ca.DM(axis)
            rots[i] = (R, t)
            rot_world[i] = rot_world[parent] @ R
            pos_world[i] = pos_world[parent] + rot_world[parent] @ t
            w_p, al_p, ac_p = omega[parent], alpha[parent], acc[parent]
            omega[i] = R.T @ w_p + a * dq[i - 1]
            alpha[i] = R.T @ al_p + a * ddq[i - 1] + ca.cross(R.T @ w_p, a * dq[i - 1])
            acc[i] = R.T @ (ac_p + ca.cross(al_p, t) + ca.cross(w_p, ca.cross(w_p, t)))
            c = ca.vertcat(*link.com)
            acc_com = acc[i] + ca.cross(alpha[i], c) + ca.cross(omega[i], ca.cross(omega[i], c))
            inertia = link.inertia_com * (a @ a.T)  # only the axis component acts in planar motion
            forces[i] = link.mass * acc_com
            moments[i] = inertia @ alpha[i] + ca.cross(omega[i], inertia @ omega[i]) + ca.cross(c, forces[i])
            potential = potential + link.mass * gravity * (pos_world[i] + rot_world[i] @ c)[2]
        tau: list[Any] = [None] * n
        for i in range(n, 0, -1):
            parent = self._tree[i - 1][0]
            tau[i - 1] = ca.dot(ca.DM(self._tree[i - 1][1]), moments[i])
            if parent > 0:
                R, t = rots[i]
                forces[parent] = forces[parent] + R @ forces[i]
                moments[parent] = moments[parent] + R @ moments[i] + ca.cross(t, R @ forces[i])
        return ca.vertcat(*tau), potential

    def mass_matrix_expr(self, q: Any, p: Any) -> ca.SX:
        """``M(q)`` including the rotor inertia, shape (2, 2)."""
        zero = ca.SX.zeros(2)
        cols = [self._rnea(q, zero, ca.DM(np.eye(2)[j]), p, 0)[0] for j in range(2)]
        rotor = rotor_inertia_matrix(p)
        return ca.horzcat(*cols) + ca.vertcat(ca.horzcat(*rotor[0]), ca.horzcat(*rotor[1]))

    def bias_expr(self, q: Any, dq: Any, p: Any) -> ca.SX:
        """``C(q, dq) dq - G(q)``, shape (2,) [Nm]."""
        return self._rnea(q, dq, ca.SX.zeros(2), p, p[14])[0]

    @staticmethod
    def friction_expr(dq: Any, p: Any) -> ca.SX:
        """``b dq + cf arctan(100 dq)``, shape (2,) [Nm] (arctan, slope 100, no 2/pi: spec 1.3)."""
        return ca.vertcat(*[p[10 + j] * dq[j] + p[12 + j] * ca.atan(100 * dq[j]) for j in range(2)])

    def rhs_expr(self, x: Any, u: Any, p: Any) -> ca.SX:
        """``[dq, M^-1 (u - C dq + G - F)]``, shape (4,), for joint torques ``u`` (selection applied)."""
        q, dq = x[:2], x[2:]
        M = self.mass_matrix_expr(q, p)
        rhs = u - self.bias_expr(q, dq, p) - self.friction_expr(dq, p)
        return ca.vertcat(dq, solve_2x2_expr(M, rhs))

    def energy_expr(self, x: Any, p: Any) -> tuple[ca.SX, ca.SX]:
        """Kinetic ``1/2 dq^T M dq`` and potential energy (zero at the shoulder) [J]."""
        q, dq = x[:2], x[2:]
        kinetic = 0.5 * ca.dot(dq, self.mass_matrix_expr(q, p) @ dq)
        return kinetic, self._rnea(q, ca.SX.zeros(2), ca.SX.zeros(2), p, p[14])[1]

    # -- functions (the others: `workbench.models.base.SymbolicTwin`) --------------------------------------------
    @cached_property
    def energy(self) -> ca.Function:
        """``E(x (4), p (15)) -> (kinetic, potential)`` [J]."""
        x, _, p, _ = self._sym
        return ca.Function("energy", [x, p], list(self.energy_expr(x, p)), ["x", "p"], ["T", "V"])


_DEFAULT: SymbolicDynamics | None = None


def symbolic_dynamics() -> SymbolicDynamics:
    """The shared `SymbolicDynamics` of the double pendulum (built once; its functions are cached)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = SymbolicDynamics()
    return _DEFAULT
