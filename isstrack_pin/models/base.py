"""The model interface shared by every mechanical system the library accepts (eq 1).

A model describes the fully actuated system

    q̇ = ∇_{p0} H0,   ṗ0 = -∇_q H0 - D0(q) ∇_{p0} H0 + G0(q) u - δ_{p0},
    H0 = ½ p0ᵀ M(q)⁻¹ p0 + V(q)

in coordinates q ∈ ℝⁿ. Units are SI: rad or m for q, kg·m² / kg for M, J for V, N·m or N
for torques.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Matrix, Vector, as_vector

if TYPE_CHECKING:
    from .kinematic_tree import TreeState

__all__ = ["JOINT_UNITS", "ModelTerms", "RobotModel", "joint_units"]

#: Position and generalised-force units of each joint kind.
JOINT_UNITS: dict[str, tuple[str, str]] = {"revolute": ("rad", "N·m"), "prismatic": ("m", "N")}


def joint_units(kinds: Sequence[str]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(position units, force units), one per coordinate, for ``RobotModel.joint_kinds``:
    rad and N·m for revolute joints, m and N for prismatic ones."""
    units = [JOINT_UNITS.get(k, JOINT_UNITS["revolute"]) for k in kinds]
    return tuple(u[0] for u in units), tuple(u[1] for u in units)


@dataclass(slots=True)
class ModelTerms:
    """Everything the observer and controller need from the model at one configuration.

    Treat it as read-only (it is shared by the geometry, the controller and the recording).

    Attributes:
        q: configuration, shape (n,).
        M: mass matrix M(q), shape (n, n) (eq 1).
        dM: mass-matrix derivatives, shape (n, n, n); ``dM[i]`` = ∂M/∂qᵢ.
        grad_V: potential gradient ∇V(q), shape (n,).
        G0: input matrix G0(q), shape (n, n).
        D0: damping matrix D0(q), shape (n, n), symmetric positive semidefinite.
        G0_inv: G0(q)⁻¹, shape (n, n) (computed from G0 when not given).
        grad_V_jac: ∂∇V/∂q, shape (n, n), when the model computes it with the rest (the
            kinematic tree's kernel does; the sampled step's geometry expansion uses it),
            else ``None``.
        tree_state: the kinematic tree's state at q when its kernel gave ∂M/∂q (the compiled
            geometry then rotates ∂M/∂q from it in O(n³)), else ``None``.
    """

    q: Vector
    M: Matrix
    dM: np.ndarray
    grad_V: Vector
    G0: Matrix
    D0: Matrix
    G0_inv: Matrix | None = None
    grad_V_jac: Matrix | None = None
    tree_state: TreeState | None = None

    def __post_init__(self) -> None:
        if self.G0_inv is None:
            self.G0_inv = np.linalg.inv(self.G0)

    @classmethod
    def stack(cls, terms: Sequence[ModelTerms]) -> ModelTerms:
        """The terms at N configurations as one object with a leading axis N on every array
        (∂∇V/∂q only if every sample has it)."""
        H = [t.grad_V_jac for t in terms]
        return cls(
            q=np.stack([t.q for t in terms]),
            M=np.stack([t.M for t in terms]),
            dM=np.stack([t.dM for t in terms]),
            grad_V=np.stack([t.grad_V for t in terms]),
            G0=np.stack([t.G0 for t in terms]),
            D0=np.stack([t.D0 for t in terms]),
            G0_inv=np.stack([cast(Matrix, t.G0_inv) for t in terms]),  # set in __post_init__
            grad_V_jac=None if any(h is None for h in H) else np.stack(cast(list[Matrix], H)),
        )


class RobotModel(ABC):
    """A fully actuated mechanical system (1) in coordinates q ∈ ℝⁿ.

    Subclasses implement :meth:`mass_matrix`, :meth:`mass_matrix_derivatives`,
    :meth:`potential` and :meth:`potential_gradient`; :meth:`terms` and
    :meth:`forward_dynamics` have generic implementations that subclasses may replace by
    faster ones.
    """

    #: Number of degrees of freedom n.
    nv: int
    #: One name per coordinate.
    joint_names: tuple[str, ...]

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        """``"revolute"`` or ``"prismatic"`` per coordinate (units: :func:`joint_units`).
        All revolute unless the model says otherwise."""
        return ("revolute",) * self.nv

    # -- configuration handling -------------------------------------------------------
    def check_configuration(self, q: ArrayLike, name: str = "q") -> Vector:
        """``q`` as a finite float64 vector of shape (nv,); raises ConfigurationError."""
        return as_vector(q, self.nv, name)

    @property
    def position_limits(self) -> tuple[Vector, Vector]:
        """Lower and upper position limits, shape (n,) each; ±inf where unbounded."""
        return np.full(self.nv, -np.inf), np.full(self.nv, np.inf)

    def joints_outside_limits(self, q: ArrayLike) -> list[str]:
        """Names of the joints whose position limits ``q`` violates."""
        lo, hi = self.position_limits
        q = np.asarray(q, dtype=np.float64)
        return [self.joint_names[i] for i in np.flatnonzero((q < lo) | (q > hi))]

    def neutral(self) -> Vector:
        """A reference configuration: the middle of finite joint limits, zero elsewhere."""
        lo, hi = self.position_limits
        finite = np.isfinite(lo) & np.isfinite(hi)
        return np.where(finite, 0.5 * (np.where(finite, lo, 0.0) + np.where(finite, hi, 0.0)), 0.0)

    # -- the terms of eq (1) ---------------------------------------------------------------
    @abstractmethod
    def mass_matrix(self, q: ArrayLike) -> Matrix:
        """M(q), symmetric positive definite, shape (n, n)."""

    @abstractmethod
    def mass_matrix_derivatives(self, q: ArrayLike) -> np.ndarray:
        """∂M/∂qᵢ stacked, shape (n, n, n); ``[i]`` is ∂M/∂qᵢ."""

    @abstractmethod
    def potential(self, q: ArrayLike) -> float:
        """Potential energy V(q) in J."""

    @abstractmethod
    def potential_gradient(self, q: ArrayLike) -> Vector:
        """∇V(q), shape (n,)."""

    def potential_hessian(self, q: ArrayLike) -> Matrix:
        """∂∇V/∂q at q, shape (n, n), symmetric (validates ``q``, then
        :meth:`_potential_hessian`)."""
        return self._potential_hessian(self.check_configuration(q))

    def _potential_hessian(self, q: Vector) -> Matrix:
        """:meth:`potential_hessian` at a validated ``q``: central differences of ∇V,
        symmetrised, unless a subclass has the derivatives (Pinocchio's gravity derivatives,
        the chain rule of a change of coordinates)."""
        n = q.shape[0]
        eps = 1e-6 * max(1.0, float(np.max(np.abs(q))))
        H = np.empty((n, n))
        for i in range(n):
            dq = np.zeros(n)
            dq[i] = eps
            H[:, i] = (self.potential_gradient(q + dq) - self.potential_gradient(q - dq)) / (
                2 * eps
            )
        return 0.5 * (H + H.T)

    def input_matrix(self, q: ArrayLike) -> Matrix:
        """G0(q), full rank, shape (n, n). Identity unless the model says otherwise."""
        return np.eye(self.nv)

    def damping_matrix(self, q: ArrayLike) -> Matrix:
        """D0(q), symmetric positive semidefinite, shape (n, n). Zero by default."""
        return np.zeros((self.nv, self.nv))

    def terms(self, q: ArrayLike) -> ModelTerms:
        """All model terms at ``q`` in one call (validates ``q``, then :meth:`_terms`)."""
        q = self.check_configuration(q)
        if type(self)._terms is RobotModel._terms:
            return self._generic_terms(q)
        return self._terms(q)

    # -- unchecked fast paths (the simulator's hot loop; arguments validated by the caller) --
    def _tree_arguments(self) -> tuple | None:
        """The model arguments of the kinematic-tree kernels, (links, parents, prismatic,
        ancestor, gravity, armature, P), when this model's M, ∂M/∂q, ∇V and ∂∇V/∂q are a
        kinematic tree's (:func:`isstrack_pin.kernels.kinematic_tree.tree_model_terms`) and its
        input and damping matrices are constant; else ``None`` (the default). The one-call
        paths (the sampled step's, the geometry's) use them after
        :func:`~.kinematic_tree.tree_terms_agree`."""
        return None

    def _terms(self, q: Vector) -> ModelTerms:
        """:meth:`terms` for a ``q`` already known to be a finite float64 vector of shape (n,).

        Subclasses replace it by one that shares work between the terms; a subclass that
        overrides only :meth:`terms` gets its own :meth:`terms` here."""
        if type(self).terms is not RobotModel.terms:
            return self.terms(q)
        return self._generic_terms(q)

    def _mass_terms(self, q: Vector) -> tuple[Matrix, np.ndarray, Vector, bool, Matrix | None]:
        """(M, D, ∇V, coriolis, ∂∇V/∂q or ``None``) at a validated ``q``, what a change of
        coordinates transforms: D is ∂M/∂q, or with ``coriolis`` the matrices C(q, e_k) with
        ∂M/∂q_k = C(q, e_k) + C(q, e_k)ᵀ (Pinocchio's, symmetrised by the consumer). From
        :meth:`_terms` unless a subclass computes them without the rest."""
        t = self._terms(q)
        return t.M, t.dM, t.grad_V, False, t.grad_V_jac

    def _generic_terms(self, q: Vector) -> ModelTerms:
        return ModelTerms(
            q=q,
            M=self.mass_matrix(q),
            dM=self.mass_matrix_derivatives(q),
            grad_V=self.potential_gradient(q),
            G0=self.input_matrix(q),
            D0=self.damping_matrix(q),
        )

    def constant_input_and_damping(self) -> tuple[Matrix, Matrix] | None:
        """(G0, D0) if both are constant matrices (the simulator then applies them without a
        call per step), else ``None``."""
        return None

    # -- plant dynamics (used by the simulator, never by the controller) -------------------
    def forward_dynamics(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> Vector:
        """Joint acceleration q̈ from M q̈ + C(q, v) v + ∇V = tau (no damping, no input map).

        ``tau`` is the total generalised force in the model's coordinates; the simulator
        adds G0 u, -D0 v and -δ itself. The generic form uses the Christoffel identity
        C(q, v) v = Ṁ v - ½ [vᵀ ∂M/∂qᵢ v]ᵢ.
        """
        q = self.check_configuration(q)
        v, tau = as_vector(v, self.nv, "v"), as_vector(tau, self.nv, "tau")
        if type(self)._forward_dynamics is RobotModel._forward_dynamics:
            return self._generic_forward_dynamics(q, v, tau, None)
        return self._forward_dynamics(q, v, tau)

    def _forward_dynamics(
        self, q: Vector, v: Vector, tau: Vector, terms: ModelTerms | None = None
    ) -> Vector:
        """:meth:`forward_dynamics` on validated arrays; ``terms`` are the model terms at q if
        the caller has them already (the generic form then needs no model call). A subclass
        that overrides only :meth:`forward_dynamics` gets its own here."""
        if type(self).forward_dynamics is not RobotModel.forward_dynamics:
            return self.forward_dynamics(q, v, tau)
        return self._generic_forward_dynamics(q, v, tau, terms)

    def _generic_forward_dynamics(
        self, q: Vector, v: Vector, tau: Vector, terms: ModelTerms | None
    ) -> Vector:
        t = self._terms(q) if terms is None else terms
        n = self.nv
        dM_v = (t.dM.reshape(n * n, n) @ v).reshape(n, n)  # [i, j] = (∂M/∂qᵢ v)_j
        # Ṁ v = Σᵢ vᵢ ∂M/∂qᵢ v, and [vᵀ ∂M/∂qᵢ v]ᵢ
        rhs = tau - v @ dM_v + 0.5 * (dM_v @ v) - t.grad_V
        return np.linalg.solve(t.M, rhs)

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> Vector:
        """M(q) a + C(q, v) v + ∇V(q): the force producing acceleration ``a`` (no damping)."""
        q = self.check_configuration(q)
        v, a = as_vector(v, self.nv, "v"), as_vector(a, self.nv, "a")
        if type(self)._inverse_dynamics is RobotModel._inverse_dynamics:
            return self._generic_inverse_dynamics(q, v, a)
        return self._inverse_dynamics(q, v, a)

    def _inverse_dynamics(self, q: Vector, v: Vector, a: Vector) -> Vector:
        """:meth:`inverse_dynamics` on validated arrays (a subclass's own public one if it
        overrides only that)."""
        if type(self).inverse_dynamics is not RobotModel.inverse_dynamics:
            return self.inverse_dynamics(q, v, a)
        return self._generic_inverse_dynamics(q, v, a)

    def _inverse_dynamics_rows(self, Q: np.ndarray, V: np.ndarray, A: np.ndarray) -> np.ndarray:
        """:meth:`_inverse_dynamics` at each row of the validated Q, V, A (N, n), shape (N, n):
        the nominal input along a whole recorded run (a subclass batches what it can)."""
        rows = [self._inverse_dynamics(q, v, a) for q, v, a in zip(Q, V, A, strict=True)]
        return np.array(rows, dtype=np.float64).reshape(Q.shape)

    def _generic_inverse_dynamics(self, q: Vector, v: Vector, a: Vector) -> Vector:
        t = self._terms(q)
        n = self.nv
        dM_v = (t.dM.reshape(n * n, n) @ v).reshape(n, n)
        return t.M @ a + v @ dM_v - 0.5 * (dM_v @ v) + t.grad_V

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> Matrix:
        """Christoffel-symbol Coriolis matrix C(q, v) with Ṁ = C + Cᵀ, shape (n, n)."""
        dM = self.mass_matrix_derivatives(q)
        v = as_vector(v, self.nv, "v")
        # C_ij = ½ Σ_k (∂M_ij/∂q_k + ∂M_ik/∂q_j - ∂M_jk/∂q_i) v_k
        c = (
            np.einsum("kij,k->ij", dM, v)
            + np.einsum("jik,k->ij", dM, v)
            - np.einsum("ijk,k->ij", dM, v)
        )
        return 0.5 * c

    def __repr__(self) -> str:
        return f"{type(self).__name__}(nv={self.nv}, joints={list(self.joint_names)})"
