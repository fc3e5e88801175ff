"""The interface every position-feedback controller implements (the ISS controller and baselines).

A controller sees only the time t and the measured configuration q. Its internal state is a
continuous part ``x_c`` (integrated by the simulator, or by the controller itself in
sampled-data use) and, for hybrid controllers, a discrete part it keeps itself and changes
only in :meth:`jump`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from ._validation import Vector

__all__ = ["PositionFeedbackController"]


class PositionFeedbackController(ABC):
    """u = κ(t, q, x_c) with ẋ_c = f(t, q, x_c) on the flow set and x_c⁺ = g(t, q, x_c) on jumps."""

    #: Number of joints n.
    nv: int
    #: Dimension of the continuous internal state x_c.
    n_states: int

    @abstractmethod
    def reset(self, t0: float, q0: Vector, **initial: Any) -> Vector:
        """Initialise the internal state at (t0, q0) and return x_c(t0)."""

    @abstractmethod
    def evaluate(self, t: float, q: Vector, x_c: Vector) -> tuple[Vector, Vector]:
        """(u, ẋ_c) at time t for measured q and internal state x_c."""

    def flow_margin(self, t: float, q: Vector, x_c: Vector) -> float:
        """≥ 0 where the controller flows, < 0 where it must jump. Continuous controllers: +inf."""
        return np.inf

    def jump(self, t: float, q: Vector, x_c: Vector) -> tuple[Vector, int]:
        """Apply the jump map (updating any discrete state): (x_c⁺, number of single jumps)."""
        return x_c, 0

    @property
    def is_hybrid(self) -> bool:
        """Whether :meth:`flow_margin` can become negative (the simulator then tracks events)."""
        return False

    def diagnostics(self, t: float, q: Vector, x_c: Vector) -> dict[str, Any]:
        """Internal signals for logging: any of ``p_hat`` (momentum estimate), ``u_o``,
        ``H_e`` (tracking storage) and ``q_d``. Empty by default."""
        return {}

    def discrete_state(self) -> dict[str, Any]:
        """The discrete part of the state (for logging), e.g. ``{"phi": φ}``."""
        return {}

    def set_discrete_state(self, state: dict[str, Any]) -> None:  # noqa: B027 - no-op default
        """Restore a state returned by :meth:`discrete_state`."""
