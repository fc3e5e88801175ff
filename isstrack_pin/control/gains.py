"""The gains of the ISS tracking controller: α, K_p, K_d of the KPES law (32), κ of the
observer (19)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Matrix, as_positive, as_spd_gain
from ..exceptions import ControllerError

__all__ = ["TrackingGains"]


@dataclass(frozen=True)
class TrackingGains:
    """Gains of the KPES law (32) and the observer (19): α > 0, K_p, K_d > 0 (n, n), κ > 0.

    The one place the gains are stored: the law (:class:`~isstrack_pin.control.law.TrackingLaw`)
    and the observer (:class:`~isstrack_pin.control.observer.HybridMomentumObserver`) of a
    controller read them from the same object."""

    alpha: float
    K_p: Matrix
    K_d: Matrix
    kappa: float

    @classmethod
    def create(
        cls, n: int, alpha: float, K_p: ArrayLike, K_d: ArrayLike, kappa: float
    ) -> TrackingGains:
        """Validate gains given as scalars, diagonals or symmetric positive-definite matrices."""
        return cls(
            alpha=as_positive(alpha, "alpha", ControllerError),
            K_p=as_spd_gain(K_p, n, "K_p", ControllerError),
            K_d=as_spd_gain(K_d, n, "K_d", ControllerError),
            kappa=as_positive(kappa, "kappa", ControllerError),
        )

    def Q(self) -> Matrix:
        """Q of eq (35), shape (2n, 2n): H̃_e = ½ [q_e; p_e]ᵀ Q [q_e; p_e]."""
        n = self.K_p.shape[0]
        a, Kp = self.alpha, self.K_p
        return np.block([[Kp, a * Kp], [a * Kp, np.eye(n) + a * a * Kp]])
