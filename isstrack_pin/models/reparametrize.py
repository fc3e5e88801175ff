"""Linear changes of coordinates r = Pθ of a mechanical system (used for the paper's
absolute angles)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels as _kernels
from .._validation import Matrix, Vector, as_matrix, as_vector
from ..exceptions import ConfigurationError
from .base import ModelTerms, RobotModel

__all__ = ["ReparametrizedModel", "reparametrize"]

#: What the congruence kernel gets for a base model that gives no ∂∇V/∂q.
_NO_HESSIAN = np.zeros((0, 0))


class ReparametrizedModel(RobotModel):
    """The system ``base`` (coordinates r) written in coordinates θ with r = Pθ.

    M_θ = PᵀM_rP, ∇V_θ = Pᵀ∇V_r, G0_θ = PᵀG0_r, D0_θ = PᵀD0_rP, C_θ = PᵀC_r P and
    ∂M_θ/∂θᵢ = Σⱼ Pⱼᵢ Pᵀ(∂M_r/∂rⱼ)P. Forces transform as τ_θ = Pᵀτ_r.
    """

    def __init__(self, base: RobotModel, P: ArrayLike, joint_names: tuple[str, ...] | None = None):
        n = base.nv
        P = as_matrix(P, n, "P", ConfigurationError)
        if abs(np.linalg.det(P)) < 1e-12 * max(1.0, np.abs(P).max()) ** n:
            raise ConfigurationError(
                "P must be invertible to define a change of coordinates r = Pθ"
            )
        self.base = base
        self.P = P
        self.P_inv = np.linalg.inv(P)
        self._PT = np.ascontiguousarray(P.T)
        self._PinvT = np.ascontiguousarray(self.P_inv.T)
        self.nv = n
        self.joint_names = (
            tuple(joint_names) if joint_names else tuple(f"theta{i + 1}" for i in range(n))
        )
        if len(self.joint_names) != n:
            raise ConfigurationError(f"joint_names must have {n} entries")

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        """The base model's kinds, coordinate by coordinate (meaningful when P mixes only
        joints of one kind, as the paper's P does)."""
        return self.base.joint_kinds

    def to_base(self, theta: ArrayLike) -> Vector:
        """r = Pθ: the base model's coordinates of a configuration θ (any leading shape)."""
        return np.asarray(theta, dtype=np.float64) @ self.P.T

    def from_base(self, r: ArrayLike) -> Vector:
        """θ = P⁻¹r."""
        return np.asarray(r, dtype=np.float64) @ self.P_inv.T

    def _r(self, q: ArrayLike) -> Vector:
        return self.P @ self.check_configuration(q)

    def mass_matrix(self, q: ArrayLike) -> Matrix:
        return self.P.T @ self.base.mass_matrix(self._r(q)) @ self.P

    def mass_matrix_derivatives(self, q: ArrayLike) -> np.ndarray:
        return self._transform_dM(self.base.mass_matrix_derivatives(self._r(q)))

    def _transform_dM(self, dM_r: np.ndarray) -> np.ndarray:
        n = self.nv
        congruent = self._PT @ dM_r @ self.P  # Pᵀ (∂M_r/∂r_j) P
        # chain rule ∂/∂θᵢ = Σ_j P_ji ∂/∂r_j
        return (self._PT @ congruent.reshape(n, n * n)).reshape(n, n, n)

    def joints_outside_limits(self, q: ArrayLike) -> list[str]:
        """Limits are the base model's, checked at r = Pθ (they are not a box in θ)."""
        return self.base.joints_outside_limits(self.to_base(q))

    def potential(self, q: ArrayLike) -> float:
        return self.base.potential(self._r(q))

    def potential_gradient(self, q: ArrayLike) -> Vector:
        return self.P.T @ self.base.potential_gradient(self._r(q))

    def input_matrix(self, q: ArrayLike) -> Matrix:
        return self.P.T @ self.base.input_matrix(self._r(q))

    def _potential_hessian(self, q: Vector) -> Matrix:
        """∂∇V_θ/∂θ = Pᵀ (∂∇V_r/∂r) P (the chain rule), from the base model's."""
        return self._PT @ self.base._potential_hessian(self.P @ q) @ self.P

    @property
    def effort_limits(self) -> Vector | None:
        """The base model's actuator limits: u is the same input in both coordinates."""
        return getattr(self.base, "effort_limits", None)

    def damping_matrix(self, q: ArrayLike) -> Matrix:
        return self.P.T @ self.base.damping_matrix(self._r(q)) @ self.P

    def constant_input_and_damping(self) -> tuple[Matrix, Matrix] | None:
        if "_constant_GD" not in self.__dict__:  # formed once (the hot path asks every call)
            base = self.base.constant_input_and_damping()
            if base is None:
                return None
            G0, D0 = base
            self._constant_GD = (self._PT @ G0, self._PT @ D0 @ self.P)
            self._constant_G0_inv = np.linalg.inv(self._constant_GD[0])
        return self._constant_GD

    def _tree_arguments(self) -> tuple | None:
        """The base model's, with P (r = Pθ), when its terms are a tree's, the input and
        damping are constant and this class's :meth:`_terms` is the one in use."""
        if type(self)._terms is not ReparametrizedModel._terms:
            return None
        if self.constant_input_and_damping() is None:
            return None
        base = self.base._tree_arguments()
        if base is None:
            return None
        return (*base[:6], np.require(self.P, np.float64, ("C", "W")))

    def _terms(self, q: Vector) -> ModelTerms:
        P, PT = self.P, self._PT
        constant = self.constant_input_and_damping()
        if constant is not None and _kernels.compiled():
            fused = getattr(self.base, "_congruent_terms", None)
            r = P @ q
            out = fused(r, P) if fused is not None else None
            if out is not None:  # a Pinocchio base with a kinematic tree: one kernel call
                M, dM, grad_V, H = out
                G0, D0 = constant
                return ModelTerms(q, M, dM, grad_V, G0, D0, self._constant_G0_inv, H)
            M_r, D_r, grad_V_r, coriolis, H_r = self.base._mass_terms(r)
            M, dM, grad_V, H = _kernels.congruence_kernel(
                P, M_r, D_r, grad_V_r, coriolis, _NO_HESSIAN if H_r is None else H_r
            )
            return ModelTerms(
                q, M, dM, grad_V, *constant, self._constant_G0_inv, H if H.size else None
            )
        t = self.base._terms(P @ q)
        G0, D0 = constant if constant is not None else (PT @ t.G0, PT @ t.D0 @ P)
        return ModelTerms(
            q,
            PT @ t.M @ P,
            self._transform_dM(t.dM),
            PT @ t.grad_V,
            G0,
            D0,
            t.G0_inv @ self._PinvT,
            None if t.grad_V_jac is None else PT @ t.grad_V_jac @ P,
        )

    def forward_dynamics(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> Vector:
        """θ̈ = P⁻¹ r̈ with r̈ from the base model's forward dynamics at τ_r = P⁻ᵀτ_θ."""
        return self._forward_dynamics(
            self.check_configuration(q), as_vector(v, self.nv, "v"), as_vector(tau, self.nv, "tau")
        )

    def _forward_dynamics(
        self, q: Vector, v: Vector, tau: Vector, terms: ModelTerms | None = None
    ) -> Vector:
        P = self.P
        return self.P_inv @ self.base._forward_dynamics(P @ q, P @ v, self._PinvT @ tau)

    def _inverse_dynamics(self, q: Vector, v: Vector, a: Vector) -> Vector:
        P = self.P
        return self._PT @ self.base._inverse_dynamics(P @ q, P @ v, P @ a)

    def _inverse_dynamics_rows(self, Q: np.ndarray, V: np.ndarray, A: np.ndarray) -> np.ndarray:
        """The base model's at the rows r = Pθ (Q Pᵀ), back as τ_θ = Pᵀτ_r (rows τ_r P)."""
        PT = self._PT
        return self.base._inverse_dynamics_rows(Q @ PT, V @ PT, A @ PT) @ self.P

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> Matrix:
        """C_θ(θ, θ̇) = Pᵀ C_r(Pθ, Pθ̇) P (the base model's Coriolis matrix, e.g. Pinocchio's)."""
        v = as_vector(v, self.nv, "v")
        return self.P.T @ self.base.coriolis_matrix(self._r(q), self.P @ v) @ self.P

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> Vector:
        """τ_θ = Pᵀ τ_r(Pθ, Pθ̇, Pθ̈)."""
        P = self.P
        v = as_vector(v, self.nv, "v")
        a = as_vector(a, self.nv, "a")
        return P.T @ self.base.inverse_dynamics(self._r(q), P @ v, P @ a)


def reparametrize(
    model: RobotModel, P: ArrayLike, joint_names: tuple[str, ...] | None = None
) -> ReparametrizedModel:
    """The same mechanical system in coordinates θ, where ``model``'s coordinates are r = Pθ.

    For the paper's 2-link arm, ``reparametrize(load_robot("two_link_vertical", gravity=9.8),
    [[1, 0], [-1, 1]])`` equals :class:`PaperArm` (eqs 51–53).
    """
    return ReparametrizedModel(model, P, joint_names)
