"""The plant interface of the sampled loop: reset, read q, apply a held input, advance."""

from __future__ import annotations

from abc import ABC, abstractmethod

from numpy.typing import ArrayLike

from .._validation import Vector
from ..models.base import RobotModel

__all__ = ["Plant"]


class Plant(ABC):
    """A simulated robot driven by a held input over each control period.

    The plant integrates eq (1) with its own physics:
    M(q)q̈ + C(q, q̇)q̇ + ∇V(q) = G0(q)u − D0(q)q̇ − δ_{p0}, the input u and the disturbance δ
    held over the period. Its state is exposed to the simulator only: :attr:`q` is what an
    encoder would read, :attr:`v` (the true velocity) is for analysis (W, H_o) and for the
    velocity oracle of the comparison study, never for a position-feedback controller.

    Attributes:
        model: the library model the plant was built from (its G0, D0 and the analysis of
            the run: p = T⁻¹(q)q̇, W, u_d).
        nv: number of degrees of freedom n.
        joint_names: one name per coordinate.
    """

    model: RobotModel
    nv: int
    joint_names: tuple[str, ...]

    @abstractmethod
    def reset(self, q: ArrayLike, v: ArrayLike) -> None:
        """Set the state to configuration q (rad or m, shape (n,)) and velocity v (shape (n,))."""

    @property
    @abstractmethod
    def q(self) -> Vector:
        """The current configuration, shape (n,) (a copy)."""

    @property
    @abstractmethod
    def v(self) -> Vector:
        """The current true velocity q̇, shape (n,) (a copy; analysis only)."""

    @abstractmethod
    def step(self, u: ArrayLike, dt: float, disturbance: ArrayLike | None = None) -> None:
        """Advance by ``dt`` s with the input u (shape (n,), N·m or N) and δ_{p0} held.

        The generalised force applied is G0 u − δ; damping D0 q̇ is the plant's own physics.
        """

    def close(self) -> None:  # noqa: B027 - nothing to release by default
        """Release engine resources."""

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
