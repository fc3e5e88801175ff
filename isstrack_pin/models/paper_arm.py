"""The paper's closed-form 2-link vertical manipulator (section 5.1, eqs 51–53, Table 2)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Matrix, Vector, as_positive, as_vector
from ..exceptions import ConfigurationError
from .base import RobotModel

__all__ = ["PaperArm"]


class PaperArm(RobotModel):
    """2-link arm in absolute link angles θ = (θ₁, θ₂) from the horizontal.

    Args:
        m1, m2: link masses in kg.
        l1, l2: link lengths in m (centres of mass at mid-link).
        J1, J2: link inertias about their centres of mass in kg·m².
        d1, d2: joint friction coefficients d_{j1}, d_{j2} in N·m·s/rad (eq 53).
        g: gravitational acceleration in m/s² (the paper uses 9.8).
    """

    def __init__(
        self,
        m1: float = 3.0,
        m2: float = 3.0,
        l1: float = 1.0,
        l2: float = 1.0,
        J1: float = 3.0 / 12.0,
        J2: float = 3.0 / 12.0,
        d1: float = 1.0,
        d2: float = 1.0,
        g: float = 9.8,
    ) -> None:
        for name, val in dict(m1=m1, m2=m2, l1=l1, l2=l2, J1=J1, J2=J2).items():
            as_positive(val, name, ConfigurationError)
        for name, val in dict(d1=d1, d2=d2, g=g).items():
            if not np.isfinite(val) or val < 0:
                raise ConfigurationError(f"{name} must be finite and non-negative, got {val!r}")
        self.m1, self.m2, self.l1, self.l2 = float(m1), float(m2), float(l1), float(l2)
        self.J1, self.J2, self.d1, self.d2, self.g = (
            float(J1),
            float(J2),
            float(d1),
            float(d2),
            float(g),
        )
        self.nv = 2
        self.joint_names = ("theta1", "theta2")
        self._c = 0.5 * self.l1 * self.l2 * self.m2

    def mass_matrix(self, q: ArrayLike) -> Matrix:
        """M₀(θ) of eq (51)."""
        th = self.check_configuration(q)
        m12 = self._c * np.cos(th[0] - th[1])
        return np.array(
            [
                [self.J1 + 0.25 * self.m1 * self.l1**2 + self.m2 * self.l1**2, m12],
                [m12, self.J2 + 0.25 * self.m2 * self.l2**2],
            ]
        )

    def mass_matrix_derivatives(self, q: ArrayLike) -> np.ndarray:
        """∂M₀/∂θᵢ of eq (51), shape (2, 2, 2)."""
        th = self.check_configuration(q)
        s = self._c * np.sin(th[0] - th[1])
        dM = np.zeros((2, 2, 2))
        dM[0, 0, 1] = dM[0, 1, 0] = -s
        dM[1, 0, 1] = dM[1, 1, 0] = s
        return dM

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> Matrix:
        """C(θ, θ̇) of eq (56) as corrected (reference-facts): ½l₁l₂m₂ sin(θ₁ − θ₂)
        [[0, θ̇₂], [−θ̇₁, 0]], shape (2, 2); the Christoffel form, so Ṁ₀ = C + Cᵀ."""
        th = self.check_configuration(q)
        v = as_vector(v, 2, "v")
        s = self._c * np.sin(th[0] - th[1])
        return np.array([[0.0, s * v[1]], [-s * v[0], 0.0]])

    def potential(self, q: ArrayLike) -> float:
        """V(θ) of eq (52)."""
        th = self.check_configuration(q)
        return float(
            self.m2 * self.g * (self.l1 * np.sin(th[0]) + 0.5 * self.l2 * np.sin(th[1]))
            + 0.5 * self.m1 * self.g * self.l1 * np.sin(th[0])
        )

    def potential_gradient(self, q: ArrayLike) -> Vector:
        """∇V(θ) from eq (52)."""
        th = self.check_configuration(q)
        return np.array(
            [
                (self.m2 + 0.5 * self.m1) * self.g * self.l1 * np.cos(th[0]),
                0.5 * self.m2 * self.g * self.l2 * np.cos(th[1]),
            ]
        )

    def input_matrix(self, q: ArrayLike) -> Matrix:
        """G₀ of eq (53)."""
        return np.array([[1.0, -1.0], [0.0, 1.0]])

    def damping_matrix(self, q: ArrayLike) -> Matrix:
        """D₀ of eq (53)."""
        return np.array([[self.d1 + self.d2, -self.d2], [-self.d2, self.d2]])
