"""The hybrid momentum observer of section 3.2 (eqs 19–20).

State: x_p ∈ ℝⁿ (flows) and φ ≥ 0 (jumps by κ). Estimate p̂ = x_p + φq of the
transformed momentum p = T(q)p0. Flow set C: λ_min(φT − symm S̄(q, p̂)) ≥ κ; on leaving
it, x_p⁺ = x_p − κq, φ⁺ = φ + κ (p̂ is unchanged), repeated until the state is back in C.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Matrix, Vector, as_positive
from ..exceptions import ControllerError
from ..geometry.momentum import MomentumGeometry, symmetric_eigvalsh

__all__ = ["HybridMomentumObserver"]

_MAX_JUMPS_AT_ONCE = 100_000


class HybridMomentumObserver:
    """Hybrid momentum observer (19) with tuning gain κ > 0 (the minimum observer damping).

    The observer needs the measured q (through its :class:`MomentumGeometry`) and the
    applied inputs u, u_o; it never sees the plant's velocity or momentum. Used alone it is a
    velocity estimator, q̇̂ = T(q)p̂, for any controller.
    """

    def __init__(self, kappa: float) -> None:
        self.kappa = as_positive(kappa, "kappa", ControllerError)

    @staticmethod
    def estimate(x_p: Vector, phi: float, q: Vector) -> Vector:
        """p̂ = x_p + φq (19), shape (n,)."""
        return x_p + phi * q

    def flow_margin(self, geom: MomentumGeometry, p_hat: Vector, phi: float) -> float:
        """λ_min(φT − symm S̄(q, p̂)) − κ: ≥ 0 in the flow set C (20), < 0 outside."""
        Sb = geom.S_bar(p_hat)
        damping = phi * geom.T - 0.5 * (Sb + Sb.T)
        return float(symmetric_eigvalsh(damping)[0]) - self.kappa

    def derivative(
        self,
        geom: MomentumGeometry,
        p_hat: Vector,
        phi: float,
        force: Vector,
        S_hat: Matrix | None = None,
    ) -> Vector:
        """ẋ_p = [S(q, p̂) − D − φT] p̂ − T∇V + G(u + u_o) of eq (20).

        ``force`` is G(q)(u + u_o), shape (n,); ``S_hat`` is S(q, p̂) if the caller already
        has it (both are passed in so that nothing is computed twice).
        """
        S_hat = geom.S(p_hat) if S_hat is None else S_hat
        return (S_hat - geom.D - phi * geom.T) @ p_hat - geom.T_grad_V + force

    def jump(self, x_p: Vector, phi: float, q: Vector) -> tuple[Vector, float]:
        """One jump (19): (x_p − κq, φ + κ)."""
        return x_p - self.kappa * q, phi + self.kappa

    def jumps_to_flow_set(
        self, geom: MomentumGeometry, p_hat: Vector, phi: float, strict: bool = True
    ) -> int:
        """How many jumps bring φ into the flow set for this (q, p̂).

        With ``strict``, the margin must end strictly positive (so that the state starts
        in the interior of C, as after an event).
        """
        Sb = geom.S_bar(p_hat)
        sym = 0.5 * (Sb + Sb.T)
        for k in range(_MAX_JUMPS_AT_ONCE):
            margin = (
                float(symmetric_eigvalsh((phi + k * self.kappa) * geom.T - sym)[0]) - self.kappa
            )
            if margin > 0.0 or (not strict and margin >= 0.0):
                return k
        raise ControllerError(
            f"the observer gain φ would need more than {_MAX_JUMPS_AT_ONCE} jumps "
            f"of κ = {self.kappa}: "
            "p̂ is unreasonably large; check the initial estimate and units"
        )

    def initial_state(
        self, geom: MomentumGeometry, p_hat0: ArrayLike, q0: Vector
    ) -> tuple[Vector, float]:
        """(x_p(0), φ(0)) for an initial estimate p̂(0).

        φ(0) is the smallest multiple of κ (from 0) that puts the state strictly inside C
        (section 5.1), and x_p(0) = p̂(0) − φ(0)q(0).
        """
        p_hat0 = np.asarray(p_hat0, dtype=np.float64)
        phi0 = self.kappa * self.jumps_to_flow_set(geom, p_hat0, 0.0)
        return p_hat0 - phi0 * q0, phi0

    @staticmethod
    def velocity_estimate(geom: MomentumGeometry, p_hat: Vector) -> Vector:
        """q̇̂ = T(q)p̂ (from q̇ = Tp, eq 11), shape (n,)."""
        return geom.T @ p_hat
