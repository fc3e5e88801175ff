"""The interface every position-feedback controller implements (the ISS controller and baselines).

A controller sees only the time t and the measured configuration q. Its internal state is a
continuous part ``x_c`` (integrated by the simulator, or by the controller itself in
sampled-data use) and, for hybrid controllers, a discrete part it keeps itself and changes
only in :meth:`jump`.

Two ways to run a controller:

* continuous time: a simulator integrates ẋ_c from :meth:`evaluate` and applies
  :meth:`jump` when :meth:`flow_margin` turns negative;
* sampled data (a real control loop): :meth:`reset` once, then :meth:`step` once per sample
  with the measured q; the returned u is held until the next sample.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector, as_vector
from ..exceptions import ConfigurationError, ControllerError

__all__ = ["PositionFeedbackController", "SampledState", "reset_for_simulation"]


@dataclass
class SampledState:
    """The sampled-data form's memory: last sample time t (s), measured q, x_c and ẋ_c there."""

    t: float
    q: Vector
    x_c: Vector
    xc_dot: Vector | None = None


class PositionFeedbackController(ABC):
    """u = κ(t, q, x_c) with ẋ_c = f(t, q, x_c) on the flow set and x_c⁺ = g(t, q, x_c) on jumps."""

    #: Number of joints n.
    nv: int
    #: Dimension of the continuous internal state x_c.
    n_states: int
    #: True only for reference controllers that are *given* the plant's true velocity (the
    #: velocity oracle of the comparison study). Simulators pass the velocity to such a
    #: controller only on the explicit opt-in ``oracle_velocity=True``; every other controller
    #: sees t and q only.
    uses_true_velocity: ClassVar[bool] = False

    @abstractmethod
    def reset(self, t0: float, q0: ArrayLike) -> Vector:
        """Initialise the internal state at (t0, q0) and return x_c(t0). Subclasses add their
        initial conditions as keyword-only arguments with defaults (the ISS controller's
        ``p_hat0``, ``phi0``; a baseline's ``x0``).

        Implementations end with ``return self._begin_sampled(t0, q0, x_c)`` so that
        :meth:`step` can follow.
        """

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

    def observe_true_velocity(self, v: Vector) -> None:
        """Receive the plant's true velocity (only controllers with ``uses_true_velocity``)."""
        raise ControllerError(
            f"{type(self).__name__} is a position-feedback controller: it takes no velocity"
        )

    def diagnostics(self, t: float, q: Vector, x_c: Vector) -> dict[str, Any]:
        """Internal signals for logging: any of ``u``, ``p_hat`` (momentum estimate), ``u_o``,
        ``H_e`` (tracking storage) and ``q_d``. Empty by default."""
        return {}

    def discrete_state(self) -> dict[str, Any]:
        """The discrete part of the state (for logging), e.g. ``{"phi": φ}``."""
        return {}

    def set_discrete_state(self, state: dict[str, Any]) -> None:  # noqa: B027 - no-op default
        """Restore a state returned by :meth:`discrete_state`."""

    # -- sampled-data form -------------------------------------------------------------------
    def _begin_sampled(self, t0: float, q0: Vector, x_c: Vector) -> Vector:
        """Start the sampled-data form at (t0, q0, x_c); returns x_c (for :meth:`reset`)."""
        x_c = np.array(x_c, dtype=np.float64)
        self._sampled = SampledState(float(t0), np.array(q0, dtype=np.float64), x_c.copy())
        return x_c

    def _sampled_checked(
        self, t: float, q_measured: ArrayLike
    ) -> tuple[SampledState, float, Vector]:
        """(memory, period h = t − t_prev, q) after validating a :meth:`step` call."""
        st: SampledState | None = getattr(self, "_sampled", None)
        if st is None:
            raise ControllerError("call reset(t0, q0) before step()")
        q = as_vector(q_measured, self.nv, "q_measured", ConfigurationError)
        t = float(t)
        h = t - st.t
        if not np.isfinite(t) or h < 0:
            raise ControllerError(f"step() needs increasing finite times: got t = {t} after {st.t}")
        return st, h, q

    def step(self, t: float, q_measured: ArrayLike) -> Vector:
        """Sampled-data form: the input u for the sample (t, q), to be held until the next one.

        Generic scheme (controllers may override it with a better one): x_c is advanced over
        the last period h by Heun's rule with the measured q taken as linear between the two
        samples — ẋ_c at the previous sample (kept from the last call) and at (t, q) with the
        Euler predictor — then a hybrid controller jumps if the flow condition fails at the
        sample, and u is evaluated at the sample.
        """
        st, h, q = self._sampled_checked(t, q_measured)
        x = st.x_c
        if h > 0.0:
            if st.xc_dot is None:
                st.xc_dot = self.evaluate(st.t, st.q, x)[1]
            k2 = self.evaluate(t, q, x + h * st.xc_dot)[1]
            x = x + 0.5 * h * (st.xc_dot + k2)
        if self.is_hybrid and self.flow_margin(t, q, x) < 0.0:
            x, _ = self.jump(t, q, x)
        u, xc_dot = self.evaluate(t, q, x)
        st.t, st.q, st.x_c, st.xc_dot = float(t), q, x, xc_dot
        return u

    @property
    def sampled_state(self) -> Vector:
        """x_c of the sampled-data form after the last :meth:`step` (a copy, for logging)."""
        st: SampledState | None = getattr(self, "_sampled", None)
        if st is None:
            raise ControllerError("call reset(t0, q0) before step()")
        return st.x_c.copy()


def reset_for_simulation(
    controller: PositionFeedbackController, t0: float, q0: Vector, init: dict | None
) -> Vector:
    """``controller.reset(t0, q0, **init)`` for a continuous-time simulator, which never
    calls :meth:`~PositionFeedbackController.step`: ``warm_up=False`` where ``reset`` takes
    it (the ISS controller's loading of its compiled step)."""
    kw = dict(init or {})
    if "warm_up" in inspect.signature(controller.reset).parameters:
        kw.setdefault("warm_up", False)
    return controller.reset(t0, q0, **kw)
