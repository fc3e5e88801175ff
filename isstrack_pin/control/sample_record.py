"""What the sampled step keeps between samples (:class:`LoopMemory`) and records at each one
(:class:`SampledStep`, ``ctrl.last``): shared by the step's general path
(:mod:`.sampled_step`) and its one-call path (:mod:`.compiled_sample`)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .._validation import Matrix, Vector
from ..geometry.momentum import MomentumGeometry

__all__ = ["LoopMemory", "SampledStep"]


class SampledStep(NamedTuple):
    """What :meth:`ISSTrackingController.step` logs at one sample (``ctrl.last``), no recomputation.

    An immutable record, new at each sample (a named tuple: a frozen dataclass would cost a
    robot loop over a microsecond per sample to build).

    Attributes:
        t: sample time in s.
        p_hat: momentum estimate p̂ = x_p + φq (19) at the sample, after any jump, shape (n,).
        qdot_hat: velocity estimate q̇̂ = T(q)p̂ (rad/s or m/s), shape (n,).
        phi: observer gain φ after the jumps of this sample.
        jumps: number of jumps (19) applied at this sample.
        flow_margin: λ_min(φT − symm S̄(q, p̂)) − κ after the jumps (> 0 inside C).
        stiffness: h·(φλ_max(T) + λ_max(D)) with h the last sample period (0 at the first
            sample); compare with :data:`~isstrack_pin.control.stiffness.STIFFNESS_THRESHOLD`.
        u: the returned torque (after the optional saturation), shape (n,), N·m or N.
        saturated: whether a torque limit clipped u at this sample (u_o (39) is then
            suspended over the period it is held: docs/saturation.md).
        saturated_samples: samples clipped since :meth:`reset`.
        loop_stiffness: the whole-loop stiffness ζ = h·(the rates of
            :class:`~isstrack_pin.control.stiffness.LoopRates`) (0 at the first sample).
        prediction_gap: ‖q − (q_prev + h q̇̂_prev)‖ / (‖q − q_prev‖ + ‖h q̇̂_prev‖): how far the
            measured q is from the q predicted one period earlier, relative to the motion over
            the period, in [0, 1]: small when the loop resolves the motion (averaged over 25
            samples: 0.11 at most on Panda at 1 kHz past the observer's first 0.2 s; 0.76 on a
            loop at ζ = 2.2 that no longer follows); 0 until two samples.
    """

    t: float
    p_hat: Vector
    qdot_hat: Vector
    phi: float
    jumps: int
    flow_margin: float
    stiffness: float
    u: Vector
    saturated: bool
    saturated_samples: int
    loop_stiffness: float = 0.0
    prediction_gap: float = 0.0


@dataclass
class LoopMemory:
    """What the step keeps between samples.

    Attributes:
        t: time of the last sample (s).
        delay: whole samples between a measurement and the step that receives it.
        xp_free: ẋ_p − G u at the last measurement, i.e. (20) without the torque.
        G: G(q) at the last measurement.
        y_e: ỹ_e (33) at the last measurement (G u_o = −ỹ_e, taken out of ``xp_free`` over
            a period whose torque was clipped).
        t_meas: time of the last measurement (s).
        times: the last ``delay + 1`` sample times; applied: the torques returned there;
            clipped: whether the torque limits clipped each of them (u_o suspended then).
        h: the last sample period (s).
        saturated_samples: samples clipped by the torque limits so far.
        warned: whether the stiffness warning was given.
        geometry: the momentum geometry at the last sample (``None`` after a sample of the
            one-call path, which forms no geometry object).
        basis: (X, Uᵀ) of the last sample in M's eigenbasis, X[i] = Uᵀ(∂T⁻¹/∂qᵢ)U, as the
            compiled forms keep it (``None`` without them): what the next sample's
            mid-period ∂T⁻¹/∂q is extrapolated from, whichever path did the last sample.
        runaway: samples with jumps since the stiffness passed
            :data:`~isstrack_pin.control.stiffness.STIFFNESS_LIMIT`.
        worst: the largest stiffness met since reset and the sample period it came with, so
            that a runaway found later (the observer state a long period left behind) still
            blames the period.
    """

    t: float
    delay: int = 0
    xp_free: Vector | None = None
    G: Matrix | None = None
    y_e: Vector | None = None
    t_meas: float | None = None
    times: deque = field(default_factory=deque)
    applied: deque = field(default_factory=deque)
    clipped: deque = field(default_factory=deque)
    fast: deque = field(default_factory=deque)  # Φ_h∇_{p_e}H̃_e held with each torque (exponential)
    h: float = 0.0
    saturated_samples: int = 0
    warned: bool = False
    geometry: MomentumGeometry | None = None
    basis: tuple[np.ndarray, Matrix] | None = None
    runaway: int = 0
    worst: tuple[float, float] = (0.0, 0.0)
    gap: float = 0.0  # the prediction gap, averaged over about _GAP_SAMPLES samples
    loop_warned: bool = False
    health_warned: bool = False
    q_prev: Vector | None = None  # the measured q of the last sample (the step's own copy)
    gap_samples: int = 0  # samples that entered the averaged gap
