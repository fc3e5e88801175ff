"""The hybrid momentum observer of section 3.2 (eqs 19–20).

State: x_p ∈ ℝⁿ (flows) and φ ≥ 0 (jumps by κ). Estimate p̂ = x_p + φq of the
transformed momentum p = T(q)p0. Flow set C: λ_min(φT − symm S̄(q, p̂)) ≥ κ; on leaving
it, x_p⁺ = x_p − κq, φ⁺ = φ + κ (p̂ is unchanged), repeated until the state is back in C.

The flow margin's plain form is :meth:`HybridMomentumObserver.flow_margin_plain`; its compiled
twin is :func:`isstrack_pin.kernels.observer.flow_margin_kernel`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels as _kernels
from .._validation import Matrix, Vector, as_positive
from ..exceptions import ControllerError
from ..geometry.linalg import symmetric_eigvalsh
from ..geometry.momentum import MomentumGeometry

__all__ = ["HybridMomentumObserver", "ObserverGain"]

_MAX_JUMPS_AT_ONCE = 100_000


class ObserverGain(Protocol):
    """Where the observer reads κ: a :class:`~isstrack_pin.control.gains.TrackingGains`."""

    @property
    def kappa(self) -> float: ...


@dataclass(frozen=True)
class _Kappa:
    kappa: float


class HybridMomentumObserver:
    """Hybrid momentum observer (19) with tuning gain κ > 0 (the minimum observer damping).

    The observer needs the measured q (through its :class:`MomentumGeometry`) and the
    applied inputs u, u_o; it never sees the plant's velocity or momentum. Used alone it is a
    velocity estimator, q̇̂ = T(q)p̂, for any controller.

    Args:
        kappa: κ > 0, or the gains object the controller keeps it in (κ is then read from
            there, so that it is stored once).

    Attributes:
        x_p: the flow state after the last sampled-data step, shape (n,) (a continuous-time
            simulator carries x_p in its own state and passes it in).
        phi: the jump state φ.

    Both change only through :meth:`set_state` (called by :meth:`reset`, :meth:`apply_jumps`
    and the sampled step).
    """

    def __init__(self, kappa: float | ObserverGain) -> None:
        if not hasattr(kappa, "kappa"):
            kappa = _Kappa(as_positive(kappa, "kappa", ControllerError))
        self._gain: ObserverGain = kappa
        self.x_p: Vector = np.zeros(0)
        self.phi = 0.0

    @property
    def kappa(self) -> float:
        """κ (19)."""
        return self._gain.kappa

    # -- the state ---------------------------------------------------------------------------
    def set_state(self, x_p: Vector | None = None, phi: float | None = None) -> None:
        """The one place x_p and φ change (either may be left as it is)."""
        if x_p is not None:
            self.x_p = x_p
        if phi is not None:
            self.phi = float(phi)

    def reset(
        self, g: MomentumGeometry, q0: Vector, p_hat0: Vector, phi0: float | None = None
    ) -> Vector:
        """The state for an initial estimate p̂(0) at q0: φ(0) the smallest multiple of κ in C
        (:meth:`initial_state`) or ``phi0`` (finite, ≥ 0), x_p(0) = p̂(0) − φ(0)q(0)."""
        if phi0 is None:
            x_p, phi = self.initial_state(g, p_hat0, q0)
        else:
            phi = float(phi0)
            if not np.isfinite(phi) or phi < 0:
                raise ControllerError(f"phi0 must be finite and non-negative, got {phi0!r}")
            x_p = p_hat0 - phi * q0
        self.set_state(x_p, phi)
        return x_p

    def apply_jumps(self, x_p: Vector, q: Vector, jumps: int) -> Vector:
        """:meth:`jump` ``jumps`` times from (x_p, :attr:`phi`): sets φ ← φ + kκ and returns
        x_p − kκq (the caller's x_p: a simulator's state, or the sampled step's)."""
        x_new, phi = self.jump(x_p, self.phi, q, jumps)
        self.set_state(phi=phi)
        return x_new

    # -- the formulas ------------------------------------------------------------------------
    @staticmethod
    def estimate(x_p: Vector, phi: float, q: Vector) -> Vector:
        """p̂ = x_p + φq (19), shape (n,)."""
        return x_p + phi * q

    def flow_margin(self, geom: MomentumGeometry, p_hat: Vector, phi: float) -> float:
        """λ_min(φT − symm S̄(q, p̂)) − κ: ≥ 0 in the flow set C (20), < 0 outside; the
        compiled twin when :func:`~isstrack_pin.kernels.compiled`, else
        :meth:`flow_margin_plain`."""
        if _kernels.compiled():
            g = geom
            return _kernels.flow_margin_kernel(g.X, g.factors, g.s, p_hat, phi, self.kappa)
        return float(self.flow_margin_plain(geom, p_hat, phi))

    def state_margin(self, geom: MomentumGeometry, x_p: Vector, q: Vector, phi: float) -> float:
        """:meth:`flow_margin` at the state (x_p, φ) and q, p̂ = x_p + φq (19) (in the compiled
        twin's own loop when compiled)."""
        if _kernels.compiled():
            g = geom
            return _kernels.state_flow_margin_kernel(g.X, g.factors, g.s, x_p, q, phi, self.kappa)
        return float(self.flow_margin_plain(geom, self.estimate(x_p, phi, q), phi))

    def flow_margin_plain(
        self, geom: MomentumGeometry, p_hat: np.ndarray, phi: float | np.ndarray
    ) -> float | np.ndarray:
        """The plain form of :meth:`flow_margin`, ½λ_min(2(φT − symm S̄)) − κ (one
        configuration, or a batch: p̂ (N, n), φ (N,) → shape (N,))."""
        return self._margin(geom.flow_damping(p_hat, phi))

    def _margin(self, damping2: np.ndarray) -> float | np.ndarray:
        """½λ_min(damping2) − κ for damping2 = 2(φT − symm S̄)
        (:meth:`~isstrack_pin.geometry.momentum.MomentumGeometry.flow_damping`)."""
        if damping2.ndim == 2:
            return 0.5 * float(symmetric_eigvalsh(damping2)[0]) - self.kappa
        return 0.5 * symmetric_eigvalsh(damping2)[..., 0] - self.kappa

    def jump(self, x_p: Vector, phi: float, q: Vector, jumps: int = 1) -> tuple[Vector, float]:
        """The jump map (19) applied ``jumps`` = k times: (x_p − kκq, φ + kκ); p̂ = x_p + φq
        is unchanged."""
        kappa = self.kappa
        return x_p - jumps * kappa * q, phi + jumps * kappa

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
        has it. The tracking law forms the same flow rearranged with its own products
        (:func:`~isstrack_pin.control.law.tracking_law`, tested against this one).
        """
        S_hat = geom.S(p_hat) if S_hat is None else S_hat
        return (S_hat - geom.D - phi * geom.T) @ p_hat - geom.T_grad_V + force

    def jumps_to_flow_set(
        self, geom: MomentumGeometry, p_hat: Vector, phi: float, strict: bool = True
    ) -> int:
        """How many jumps bring φ into the flow set for this (q, p̂): the least k ≥ 0 with
        the margin of :meth:`flow_margin_plain` at φ + kκ positive (``strict``, so that the
        state starts in the interior of C, as after an event) or non-negative."""
        kappa = self.kappa
        if _kernels.compiled() and geom.T.ndim == 2:
            g = geom  # the compiled twin of the margin (flow_margin), as in the step's jumps
            for k in range(_MAX_JUMPS_AT_ONCE):
                margin = _kernels.flow_margin_kernel(
                    g.X, g.factors, g.s, p_hat, phi + k * kappa, kappa
                )
                if margin > 0.0 or (not strict and margin >= 0.0):
                    return k
            raise self._too_many_jumps()
        minus_sym2 = geom.flow_damping(p_hat, 0.0)  # −2 symm S̄, the same for every k
        for k in range(_MAX_JUMPS_AT_ONCE):
            margin = self._margin((2.0 * (phi + k * kappa)) * geom.T + minus_sym2)
            if margin > 0.0 or (not strict and margin >= 0.0):
                return k
        raise self._too_many_jumps()

    def _too_many_jumps(self) -> ControllerError:
        return ControllerError(
            f"the observer gain φ would need more than {_MAX_JUMPS_AT_ONCE} jumps "
            f"of κ = {self.kappa}: "
            "p̂ is unreasonably large; check the initial estimate and units"
        )

    def initial_state(
        self, geom: MomentumGeometry, p_hat0: ArrayLike, q0: Vector
    ) -> tuple[Vector, float]:
        """(x_p(0), φ(0)) for an initial estimate p̂(0) (the state is not changed).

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
