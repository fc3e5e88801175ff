"""A :class:`RobotModel` backed by a Pinocchio model: CRBA, Coriolis matrix, gravity and ABA."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import kernels as _kernels
from .._validation import Matrix, Vector, as_vector
from ..exceptions import ModelError
from .base import ModelTerms, RobotModel
from .kinematic_tree import STATE_ABOVE, KinematicTree, kinematic_tree

__all__ = ["LoadInfo", "PinocchioModel"]


@dataclass(frozen=True)
class LoadInfo:
    """How a model was built from its URDF (reported by ``isstrack inspect``).

    Attributes:
        source: the file path, robot name or ``"<xml string>"``.
        urdf_path: the URDF file used, if any.
        locked_joints: joints locked at zero and removed from q.
        converted_joints: ``continuous`` joints rewritten as unbounded revolute joints.
        urdf_xml: the (rewritten) URDF text Pinocchio parsed.
        package_dirs: directories searched for ``package://`` mesh paths.
        default_locked_joints: the part of ``locked_joints`` locked by default (gripper,
            mimic joints), not asked for by the caller.
        mjcf_path: the MJCF file, for a robot loaded from MJCF (then ``urdf_xml`` is empty).
    """

    source: str
    urdf_path: str | None
    locked_joints: tuple[str, ...] = ()
    converted_joints: tuple[str, ...] = ()
    urdf_xml: str = field(default="", repr=False)
    package_dirs: tuple[str, ...] = ()
    default_locked_joints: tuple[str, ...] = ()
    mjcf_path: str | None = None


def _joint_kind(shortname: str) -> str:
    """``"prismatic"`` for Pinocchio's JointModelPX/PY/PZ/PrismaticUnaligned, else revolute."""
    prismatic = shortname in {"JointModelPX", "JointModelPY", "JointModelPZ"}
    return "prismatic" if prismatic or shortname.startswith("JointModelPrismatic") else "revolute"


class PinocchioModel(RobotModel):
    """A fixed-base robot with n one-DOF joints, its terms computed by Pinocchio.

    M(q) comes from CRBA, ∂M/∂q_k = C(q, e_k) + C(q, e_k)ᵀ from Pinocchio's Coriolis
    matrix (Ṁ = C + Cᵀ), ∇V from the generalised gravity and the plant's accelerations
    from ABA. Damping D0 and input matrix G0 are constant matrices.

    On the hot path (:meth:`_terms`, with the compiled kernels) ∂M/∂q comes instead from one
    pass of forward kinematics over the model's :class:`~.kinematic_tree.KinematicTree`,
    3× cheaper than the n Coriolis matrices on a Panda and 4× at 48 DOF, with ∂∇V/∂q
    besides; it equals them to rounding
    (tested to 1e-12), and :meth:`mass_matrix_derivatives` keeps Pinocchio's route.

    Build it with :func:`isstrack_pin.load_robot`.
    """

    def __init__(self, model: pin.Model, D0: Matrix, G0: Matrix, info: LoadInfo) -> None:
        self.model = model
        self.data = model.createData()
        self.nv = int(model.nv)
        self.joint_names = tuple(model.names[i] for i in range(1, model.njoints))
        self._joint_kinds = tuple(
            _joint_kind(model.joints[i].shortname()) for i in range(1, model.njoints)
        )
        self.info = info
        self._D0 = np.array(D0, dtype=np.float64)
        self._G0 = np.array(G0, dtype=np.float64)
        self._G0_inv = np.linalg.inv(self._G0)
        self._G0.flags.writeable = False
        self._G0_inv.flags.writeable = False
        self._D0.flags.writeable = False
        self._eye = np.eye(self.nv)
        self.tree = kinematic_tree(model)  # None: ∂M/∂q from the Coriolis matrices only

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        """From the Pinocchio joint types (JointModelP*: prismatic, else revolute)."""
        return self._joint_kinds

    @property
    def gravity(self) -> float:
        """Magnitude of the gravitational acceleration in m/s²."""
        return float(np.linalg.norm(self.model.gravity.linear))

    @property
    def position_limits(self) -> tuple[Vector, Vector]:
        return self.model.lowerPositionLimit.copy(), self.model.upperPositionLimit.copy()

    @property
    def effort_limits(self) -> Vector:
        """The URDF's ``<limit effort>`` per joint, shape (n,), N·m or N (0 where absent)."""
        return np.asarray(self.model.effortLimit, dtype=np.float64).copy()

    @property
    def velocity_limits(self) -> Vector:
        """The URDF's ``<limit velocity>`` per joint, shape (n,), rad/s or m/s (0 or inf where
        the file gives none, as Pinocchio reads it)."""
        return np.asarray(self.model.velocityLimit, dtype=np.float64).copy()

    def mass_matrix(self, q: ArrayLike) -> Matrix:
        q = self.check_configuration(q)
        return pin.crba(self.model, self.data, q).copy()

    def mass_matrix_derivatives(self, q: ArrayLike) -> np.ndarray:
        q = self.check_configuration(q)
        return self._dM(q)

    def _dM(self, q: Vector) -> np.ndarray:
        """∂M/∂q_k = C(q, e_k) + C(q, e_k)ᵀ, shape (n, n, n): n Coriolis calls, one addition."""
        C = self._coriolis_stack(q)
        return C + C.transpose(0, 2, 1)

    def _coriolis_stack(self, q: Vector) -> np.ndarray:
        """C(q, e_k) for k = 1..n, shape (n, n, n): Pinocchio's Coriolis matrix at unit
        velocities (Ṁ = C + Cᵀ)."""
        model, data, eye = self.model, self.data, self._eye
        C = np.empty((self.nv, self.nv, self.nv))
        for k in range(self.nv):
            C[k] = pin.computeCoriolisMatrix(model, data, q, eye[k])
        return C

    def potential(self, q: ArrayLike) -> float:
        q = self.check_configuration(q)
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    def potential_gradient(self, q: ArrayLike) -> Vector:
        q = self.check_configuration(q)
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def _potential_hessian(self, q: Vector) -> Matrix:
        """∂∇V/∂q by Pinocchio's ``computeGeneralizedGravityDerivatives`` (on the compiled
        path the kinematic tree's comes with the terms, ``ModelTerms.grad_V_jac``)."""
        return np.array(pin.computeGeneralizedGravityDerivatives(self.model, self.data, q))

    def input_matrix(self, q: ArrayLike) -> Matrix:
        return self._G0.copy()

    def damping_matrix(self, q: ArrayLike) -> Matrix:
        return self._D0.copy()

    def constant_input_and_damping(self) -> tuple[Matrix, Matrix]:
        return self._G0, self._D0

    def _tree_arguments(self) -> tuple | None:
        """The tree's arrays, Pinocchio's armature and an empty P, as writable C-ordered
        arrays (numba compiles one signature per layout and flag), when the model has a
        tree and its own terms are this class's (a subclass's :meth:`_terms` is its own)."""
        if self.tree is None or type(self)._terms is not PinocchioModel._terms:
            return None
        if "_tree_args" not in self.__dict__:  # (formed once: the hot paths ask every call)
            tree, own = self.tree, cast(Any, ("C", "W"))  # (numpy's stubs: literals)
            self._tree_args = (
                *(np.require(a, requirements=own)
                  for a in (tree.links, tree.parents, tree.prismatic, tree.ancestor)),
                *(np.require(a, np.float64, own)
                  for a in (tree.gravity, self.model.armature, np.empty((0, 0)))),
            )  # fmt: skip
        return self._tree_args

    def _terms(self, q: Vector) -> ModelTerms:
        """CRBA, generalised gravity and ∂M/∂q: the calls the geometry needs (with the tree's
        state when its kernel gives ∂M/∂q for more than ``STATE_ABOVE`` joints)."""
        tree = self._usable_tree()
        if tree is not None and self.nv > STATE_ABOVE:
            M, grad_V = self._crba_and_gravity(q)
            _, dM, H_tree, state = tree.mass_terms_and_state(q)
            return ModelTerms(q, M, dM, grad_V, self._G0, self._D0, self._G0_inv, H_tree, state)
        M, D, grad_V, coriolis, H = self._mass_terms(q)
        dM = D + D.transpose(0, 2, 1) if coriolis else D
        return ModelTerms(q, M, dM, grad_V, self._G0, self._D0, self._G0_inv, H)

    def _mass_terms(self, q: Vector) -> tuple[Matrix, np.ndarray, Vector, bool, Matrix | None]:
        """CRBA, generalised gravity, and ∂M/∂q with ∂∇V/∂q from the kinematic tree's
        kernel, or without it the n Coriolis matrices C(q, e_k) (not summed; the flag says
        which) and no ∂∇V/∂q."""
        M, grad_V = self._crba_and_gravity(q)
        tree = self._usable_tree()
        if tree is not None:
            _, dM, H = tree.mass_terms(q)
            return M, dM, grad_V, False, H
        return M, self._coriolis_stack(q), grad_V, True, None

    def _congruent_terms(self, r: Vector, P: Matrix) -> tuple | None:
        """(M, ∂M/∂θ, ∇V, ∂∇V/∂θ) in coordinates θ with r = Pθ at a validated r (CRBA and
        gravity, then one call of the tree's kernel), or ``None`` without a tree or kernels
        (the caller then transforms :meth:`_mass_terms`)."""
        tree = self._usable_tree()
        if tree is None:
            return None
        return tree.congruent_terms(P, r, *self._crba_and_gravity(r))

    def _crba_and_gravity(self, q: Vector) -> tuple[Matrix, Vector]:
        """M(q) by CRBA and ∇V(q) by the generalised gravity (copies of Pinocchio's data)."""
        model, data = self.model, self.data
        M = pin.crba(model, data, q).copy()
        return M, pin.computeGeneralizedGravity(model, data, q).copy()

    def _usable_tree(self) -> KinematicTree | None:
        """The kinematic tree whose kernel gives ∂M/∂q (a tree, and the kernels), or None."""
        return self.tree if _kernels.compiled() else None

    def forward_dynamics(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> Vector:
        """Pinocchio's ABA (it applies gravity and Coriolis forces, not damping)."""
        return self._forward_dynamics(
            self.check_configuration(q), as_vector(v, self.nv, "v"), as_vector(tau, self.nv, "tau")
        )

    def _forward_dynamics(
        self, q: Vector, v: Vector, tau: Vector, terms: ModelTerms | None = None
    ) -> Vector:
        """ABA is O(n) and needs none of the terms (``terms`` is ignored)."""
        return pin.aba(self.model, self.data, q, v, tau).copy()

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> Vector:
        """Pinocchio's RNEA (gravity and Coriolis forces, no damping)."""
        return self._inverse_dynamics(
            self.check_configuration(q), as_vector(v, self.nv, "v"), as_vector(a, self.nv, "a")
        )

    def _inverse_dynamics(self, q: Vector, v: Vector, a: Vector) -> Vector:
        return pin.rnea(self.model, self.data, q, v, a).copy()

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> Matrix:
        q = self.check_configuration(q)
        return pin.computeCoriolisMatrix(
            self.model, self.data, q, as_vector(v, self.nv, "v")
        ).copy()

    def frame_position(self, q: ArrayLike, frame: str) -> Vector:
        """World position of a frame, shape (3,), in m."""
        if not self.model.existFrame(frame):
            names = [f.name for f in self.model.frames]
            raise ModelError(f"no frame named {frame!r}. Frames are: {', '.join(names)}")
        fid = self.model.getFrameId(frame)
        pin.framesForwardKinematics(self.model, self.data, self.check_configuration(q))
        return self.data.oMf[fid].translation.copy()

    def end_effector_frame(self) -> str:
        """Name of the last frame of the kinematic chain (the tool, by convention)."""
        return self.model.frames[len(self.model.frames) - 1].name
