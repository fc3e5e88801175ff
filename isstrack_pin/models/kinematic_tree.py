"""The constants of a Pinocchio model's kinematic tree, for the compiled ∂M/∂q.

:func:`kinematic_tree` reads them once per model (joint placements, axes, kinds, body
inertias, the ancestor relation, gravity); :meth:`KinematicTree.mass_terms` then gives M(q),
∂M/∂q and ∂∇V/∂q from one pass of forward kinematics in compiled code
(:mod:`isstrack_pin.kernels.kinematic_tree`). Pinocchio's route, n Coriolis matrices
C(q, e_k) with ∂M/∂q_k = C + Cᵀ, repeats the kinematics n times; it stays the reference the
kernel is tested against, and the route used without numba or for joints the tree does not
describe.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .. import kernels as _kernels
from .._validation import Matrix, Vector

__all__ = ["STATE_ABOVE", "KinematicTree", "TreeState", "kinematic_tree"]

#: Above this many joints a model's terms carry the tree's state and the geometry rotates
#: ∂M/∂q from it (6 n³ multiply-adds) instead of from ∂M/∂q itself (4 n⁴, in two BLAS
#: products and with three fewer arrays to return: faster for a small robot; 12 joints 82
#: against 87 µs per evaluation, 24 joints 267 against 234 µs).
STATE_ABOVE = 16


class TreeState(NamedTuple):
    """The tree's state at one q, in the world frame at its origin (Pinocchio's order, linear
    then angular): what :func:`isstrack_pin.kernels.kinematic_tree.rotated_mass_derivatives_to`
    needs to form Uᵀ(∂M/∂q_k)U without ∂M/∂q."""

    #: joint motion axes S_i, shape (n, 6).
    S: np.ndarray
    #: composite spatial inertias Y_i of the subtrees [m, m·c (3), I about the origin (9)],
    #: shape (n, 13).
    Y: np.ndarray
    #: F_i = Y_i S_i, shape (n, 6).
    F: np.ndarray
    #: the parent joint of each joint (−1 for the base), shape (n,).
    parents: np.ndarray


@dataclass(frozen=True)
class KinematicTree:
    """A fixed-base tree of n one-DOF joints, joint i (0-based) moving coordinate i.

    Attributes:
        links: per joint, shape (n, 28): its placement in the parent's frame (rotation row
            by row, 9; translation, 3, m), its unit axis in the joint frame (3) and its
            body's inertia in the joint frame (mass, kg; com, 3, m; inertia about the com
            row by row, 9, kg·m²).
        parents: parent joint of each joint, −1 for the base, shape (n,); parents[i] < i.
        prismatic: whether each joint is prismatic (else revolute), shape (n,).
        ancestor: ``ancestor[i, j]``: joint i is j or one of j's ancestors, shape (n, n).
        gravity: the gravitational acceleration in the world frame, shape (3,), m/s².
    """

    links: np.ndarray
    parents: np.ndarray
    prismatic: np.ndarray
    ancestor: np.ndarray
    gravity: np.ndarray

    def mass_terms(self, q: Vector) -> tuple[Matrix, np.ndarray, Matrix]:
        """(M(q), ∂M/∂q, ∂∇V/∂q) for a validated q, shapes (n, n), (n, n, n) (``[k]`` =
        ∂M/∂q_k) and (n, n)."""
        return _kernels.mass_derivatives_kernel(
            q, self.links, self.parents, self.prismatic, self.ancestor, self.gravity
        )

    def mass_terms_and_state(self, q: Vector) -> tuple[Matrix, np.ndarray, Matrix, TreeState]:
        """:meth:`mass_terms` and the tree's state at q (:class:`TreeState`), from which the
        geometry rotates ∂M/∂q into M's eigenbasis in O(n³)."""
        M, dM, H, S, Y, F = _kernels.mass_derivatives_state_kernel(
            q, self.links, self.parents, self.prismatic, self.ancestor, self.gravity
        )
        return M, dM, H, TreeState(S, Y, F, self.parents)

    def congruent_terms(
        self, P: Matrix, r: Vector, M_r: Matrix, grad_V_r: Vector
    ) -> tuple[Matrix, np.ndarray, Vector, Matrix]:
        """(PᵀM_rP, ∂M_θ/∂θ, Pᵀ∇V_r, ∂∇V_θ/∂θ) in coordinates θ with r = Pθ, one kernel call:
        the tree's ∂M/∂r and ∂∇V/∂r at r, with M_r and ∇V_r given (CRBA's, gravity's)."""
        return _kernels.congruent_terms_kernel(
            P, r, M_r, grad_V_r, self.links, self.parents, self.prismatic, self.ancestor,
            self.gravity,
        )  # fmt: skip


def kinematic_tree(model: pin.Model) -> KinematicTree | None:
    """The tree of ``model``, or ``None`` when a joint is not a one-DOF revolute or
    prismatic joint with a constant axis moving coordinate (joint index − 1)."""
    n = int(model.nv)
    if model.nq != n or model.njoints != n + 1:
        return None
    parents = np.empty(n, dtype=np.int64)
    links = np.empty((n, 28))
    prismatic = np.empty(n, dtype=np.bool_)
    q0 = pin.neutral(model)
    for i in range(1, n + 1):
        joint = model.joints[i]
        if joint.nv != 1 or joint.idx_v != i - 1 or joint.idx_q != i - 1:
            return None
        name = joint.shortname()
        if not (name.startswith("JointModelR") or name.startswith("JointModelP")):
            return None
        if "Unbounded" in name or name.startswith("JointModelRUB"):
            return None
        data = joint.createData()
        joint.calc(data, q0)
        S = np.asarray(data.S, dtype=np.float64).reshape(6)
        linear, angular = S[:3], S[3:]
        is_prismatic = not np.any(angular)
        axis = linear if is_prismatic else angular
        if np.any(linear) == np.any(angular) or abs(np.linalg.norm(axis) - 1.0) > 1e-12:
            return None  # not a pure rotation or translation about a unit axis
        parents[i - 1] = int(model.parents[i]) - 1
        placement, inertia = model.jointPlacements[i], model.inertias[i]
        links[i - 1, :9] = np.asarray(placement.rotation).reshape(9)
        links[i - 1, 9:12] = placement.translation
        links[i - 1, 12:15] = axis
        links[i - 1, 15] = inertia.mass
        links[i - 1, 16:19] = inertia.lever
        links[i - 1, 19:] = np.asarray(inertia.inertia).reshape(9)
        prismatic[i - 1] = is_prismatic
    ancestor = np.zeros((n, n), dtype=np.bool_)
    for j in range(n):
        i = j
        while i >= 0:
            ancestor[i, j] = True
            i = parents[i]
    gravity = np.array(model.gravity.linear, dtype=np.float64)
    return KinematicTree(links, parents, prismatic, ancestor, gravity)
