"""How stiff the observer makes the closed loop, and a warning before a run that an explicit
solver would take very long (issue 7: a large κ used to run for minutes without a word).

The observer flow (20) has the rate φλ_max(T) + λ_max(D) at most; an explicit Runge–Kutta
method is stable only for steps below about c / rate (c ≈ 3.3 for RK45), so the run needs
about rate · span / c steps whatever the tolerance.
"""

from __future__ import annotations

import warnings

from .._validation import Vector
from ..control.interface import PositionFeedbackController
from ..control.iss_controller import ISSTrackingController
from ..exceptions import SlowSimulationWarning

__all__ = ["SLOW_STEPS", "observer_stiffness", "warn_if_stiff"]

#: An explicit method needs about ``stiffness · span / _STABILITY[method]`` steps.
_STABILITY = {"RK45": 3.3, "RK23": 2.5, "DOP853": 6.0}
#: Warn above this many predicted steps (a few seconds of wall time on a 2-link arm).
SLOW_STEPS = 50_000


def observer_stiffness(controller: PositionFeedbackController, q: Vector) -> float | None:
    """φλ_max(T(q)) + λ_max(D(q)) in 1/s: the fastest rate of the observer flow (20), or
    ``None`` for a controller without the observer."""
    if not isinstance(controller, ISSTrackingController):
        return None
    g = controller.geometry(q)
    return float(controller.phi) * g.lambda_max_T + g.lambda_max_D


def warn_if_stiff(
    controller: PositionFeedbackController, q0: Vector, span: float, method: str
) -> None:
    """Warn (:class:`SlowSimulationWarning`) when an explicit method will need more than
    :data:`SLOW_STEPS` steps for the observer's stiffness, naming a κ that would be fast."""
    c = _STABILITY.get(method)
    if c is None or not isinstance(controller, ISSTrackingController):
        return
    sigma = observer_stiffness(controller, q0)
    if sigma is None or sigma * span / c <= SLOW_STEPS:
        return
    kappa = float(controller.gains.kappa)
    lam_T = controller.geometry(q0).lambda_max_T
    lam_D = sigma - float(controller.phi) * lam_T
    phi_per_kappa = max(float(controller.phi) / kappa, 1.0)
    fast = (SLOW_STEPS * c / span - lam_D) / (phi_per_kappa * lam_T)
    advice = (
        f"κ ≤ {fast:.3g} would be fast"
        if fast > 0
        else "the damping D = T D0 T alone makes it stiff, whatever κ"
    )
    warnings.warn(
        f"the observer stiffness φλ_max(T) + λ_max(D) ≈ {sigma:.3g} 1/s at κ = {kappa:g} makes "
        f"{method} take about {sigma * span / c:.2g} steps for {span:g} s: {advice}, "
        "or use method='LSODA' (a stiff solver)",
        SlowSimulationWarning,
        stacklevel=3,
    )
