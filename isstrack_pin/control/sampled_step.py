"""The second-order sampled-data step of the ISS controller, one sample at a time.

:class:`SampledDataStep` carries out the scheme documented on
:meth:`~isstrack_pin.control.iss_controller.ISSTrackingController.step`: Heun's rule for the
observer (19)–(20) over the last period, the jump rule at the sample, and the torque for the
middle of the coming hold period. Each sample runs the named steps :meth:`~SampledDataStep.
observer_update`, :meth:`~SampledDataStep.jumps`, :meth:`~SampledDataStep.torque`,
:meth:`~SampledDataStep.saturate`, :meth:`~SampledDataStep.check_stiffness` and
:meth:`~SampledDataStep.record` (a :class:`SampledStep`).

The step reaches the law through :class:`StepLaw` (what
:class:`~isstrack_pin.control.law.TrackingLaw` offers) and the observer through its own
methods; x_p and φ change only through the observer. With the compiled kernels the arithmetic
of a sample is one kernel call, two at a sample with jumps (the twin
:mod:`isstrack_pin.kernels.sampled_step`), and with the exponential scheme on a kinematic tree
the whole sample, model terms and jumps included, is one call
(:mod:`.compiled_sample`, tried first by :meth:`~SampledDataStep.__call__`); the plain path
(:meth:`~SampledDataStep._plain_heun`, :meth:`~SampledDataStep._plain_torque` and the
exponential ones) is the form they are tested against to 1e-12.
"""

from __future__ import annotations

import math
import warnings
from collections import deque
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol, cast

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels as _kernels
from .._validation import Matrix, Vector
from ..exceptions import (
    CompilingKernelsWarning,
    ControllerError,
    SampledLoopHealthWarning,
    SampledLoopStiffnessWarning,
)
from ..geometry.linalg import symmetric_eigh
from ..geometry.momentum import MomentumGeometry, momentum_geometry
from ..geometry.prediction import GEOMETRY_PREDICTIONS, predicted_geometry
from ..interrupts import is_interrupt
from ..models.base import ModelTerms, RobotModel
from ..trajectories import Trajectory
from .compiled_sample import compiled_sample
from .exponential import etd2_step, fast_hold_weights, stiff_basis
from .gains import TrackingGains
from .law import ControlOutput
from .observer import HybridMomentumObserver
from .sample_record import LoopMemory, SampledStep
from .stiffness import (
    STIFFNESS_LIMIT,
    STIFFNESS_THRESHOLD,
    LoopRates,
    gain_bounds,
    loop_advice,
    loop_ran_away,
    loop_too_long,
    period_too_long,
    rate_terms,
    sampled_stiffness,
    stiffness_advice,
)

#: The observer-update and hold schemes of :class:`SampledDataStep`.
SCHEMES = ("heun", "exponential")
#: The scheme a controller uses unless told otherwise.
DEFAULT_SCHEME = "exponential"

__all__ = [
    "DEFAULT_SCHEME",
    "GAP_THRESHOLD",
    "LOOP_STIFFNESS_THRESHOLD",
    "SCHEMES",
    "LoopMemory",
    "SampledDataStep",
    "SampledStep",
    "StepLaw",
]

#: ``SampledDataStep._one_call`` before the first sample decides it.
_UNSET: Any = object()
#: Samples with jumps at a stiffness above :data:`STIFFNESS_LIMIT` that count as a runaway.
_RUNAWAY_SAMPLES = 3
#: The prediction gap is averaged over about this many samples (an exponential average), so
#: that the turning points of a motion (q̇ ≈ 0, the relative gap near 1 for a sample or two)
#: do not count.
_GAP_SAMPLES = 25
#: The loop-health warning: the averaged prediction gap above this while the whole-loop
#: stiffness ζ is above :data:`LOOP_STIFFNESS_THRESHOLD`.
GAP_THRESHOLD = 0.5
#: The largest term of the whole-loop stiffness (h times the largest of
#: :class:`~.stiffness.LoopRates`) above which the gain warning and the health monitor speak:
#: each term alone keeps a 1-DOF loop stable up to 1.85–1.99 (:mod:`.stiffness`); their sum
#: ζ is recorded (the KUKA iiwa at 100 Hz tracks at ζ = 1.67, but TIAGo dual's loop diverges
#: from ζ ≈ 0.96 with its largest term 0.7: below this threshold, without a warning; see
#: :mod:`.stiffness`).
LOOP_STIFFNESS_THRESHOLD = 1.5


class StepLaw(Protocol):
    """What the sampled step needs of the control law (:class:`~isstrack_pin.control.law.
    TrackingLaw` has it): the reference, the gains, the model flags and the law itself."""

    trajectory: Trajectory
    gains: TrackingGains
    undamped: bool
    unit_input: bool
    damping_scale: float | None

    def step_output(
        self, t: float, q: Vector, x_p: Vector, phi: float, g: MomentumGeometry,
        same_instant: bool = False,
    ) -> ControlOutput: ...  # fmt: skip

    def constants(self, terms: ModelTerms | None) -> np.ndarray: ...


class _Sample(NamedTuple):
    """One sample in the making: its times, the measured q and its geometry, and which path."""

    t: float
    t_m: float  # when q was measured (``delay`` samples ago)
    h: float  # the sample period (the last positive one)
    h_m: float  # the interval since the previous measurement
    tau: float  # from t_m to the middle of the coming hold period
    q: Vector
    g: MomentumGeometry
    heun: bool  # the observer flows over [t_m − h_m, t_m]
    suspend: bool  # u_o = 0 over that interval (its torque was clipped)
    compiled: bool


class SampledDataStep:
    """The second-order sampled-data step (the one an :class:`ISSTrackingController` owns).

    Args:
        model: the controller's model (∂∇V/∂q, and the geometry for ``"exact"``).
        law: the control law (:class:`StepLaw`).
        observer: the observer whose state (x_p, φ) the step advances.
        geometry: q ↦ the momentum geometry at q (the controller's cached one).
        prediction: ``geometry_prediction`` (one of
            :data:`~isstrack_pin.geometry.prediction.GEOMETRY_PREDICTIONS`).
        delay: whole samples between a measurement and its step call.
        torque_limits: |u| limits, shape (n,), or None.
        scheme: ``"heun"`` (Heun's rule for the observer and the mid-period torque; compiled
            twin) or ``"exponential"`` (:mod:`.exponential`: stable at every sample period for
            the observer's φ and the damping; plain numpy for now).
    """

    def __init__(
        self,
        model: RobotModel,
        law: StepLaw,
        observer: HybridMomentumObserver,
        geometry: Callable[[Vector], MomentumGeometry],
        *,
        prediction: str = "expand",
        delay: int = 0,
        torque_limits: Vector | None = None,
        scheme: str = DEFAULT_SCHEME,
    ) -> None:
        if prediction not in GEOMETRY_PREDICTIONS:
            raise ControllerError(
                f"geometry_prediction must be one of {GEOMETRY_PREDICTIONS}, got {prediction!r}"
            )
        if int(delay) != delay or delay < 0:
            raise ControllerError(f"measurement_delay must be a whole number ≥ 0, got {delay!r}")
        self.model, self.law, self.observer, self.geometry = model, law, observer, geometry
        self.prediction = prediction
        self.delay = int(delay)
        self.torque_limits = torque_limits
        self.memory: LoopMemory | None = None
        self.last: SampledStep | None = None  # the record of the last sample
        self._bounds: tuple[TrackingGains, tuple[float, float, float]] | None = None
        if scheme not in SCHEMES:
            raise ControllerError(f"sampled_scheme must be one of {SCHEMES}, got {scheme!r}")
        self.scheme = scheme
        self._fast_pending: Vector | None = None  # the fast term held with the coming torque
        self._lam_D: float | None = None  # λ_max(D) of the current sample (check_stiffness)
        self._modes: tuple | None = None  # (g, D's eigendecomposition at g) (_damping_modes)
        self._one_call: Any = _UNSET  # a CompiledSample (the sample in one call) or None

    def reset(self, t0: float) -> None:
        """Forget the loop: the next call is the first sample after ``t0``."""
        self.memory, self.last = LoopMemory(float(t0), delay=self.delay), None
        self._one_call = _UNSET  # decided at the first sample (a simulation never asks)

    # -- one sample ------------------------------------------------------------------------
    def __call__(self, t: float, q_measured: ArrayLike) -> Vector:
        """The torque to hold from sample (t, q) (see :meth:`ISSTrackingController.step`)."""
        mem = self.memory
        if mem is None:
            raise ControllerError("call reset(t0, q0) before step()")
        one_call = self._one_call
        if one_call is _UNSET:
            one_call = self._one_call = compiled_sample(self)
        if one_call is not None and mem.delay == 0 and _kernels.compiled():
            u = one_call(mem, t, q_measured)
            if u is not None:
                return u
        try:
            return self._sample(mem, t, q_measured)
        except np.linalg.LinAlgError as exc:  # an eigensolver met a non-finite matrix
            raise ControllerError(
                f"the sampled step failed at t = {float(t):g} s ({exc}): the observer state "
                f"is not finite or too large (max |x_p| = {np.abs(self.observer.x_p).max():.3g})"
            ) from exc

    def _sample(self, mem: LoopMemory, t: float, q_measured: ArrayLike) -> Vector:
        """:meth:`__call__` by the general path."""
        smp = self._begin(mem, t, q_measured)
        x, margin, p_hat, torque = self.observer_update(mem, smp)
        jumps = 0
        if margin < 0.0 or not math.isfinite(margin):  # outside C (20)
            x, jumps, margin = self.jumps(mem, smp, x, p_hat)
        self.observer.set_state(x_p=x)
        if torque is None:
            torque = self.torque(mem, smp)
        u, xp_free, G, qdot_hat, lam_D, y_e = torque
        z = self.check_stiffness(mem, smp, u, jumps, lam_D)
        saturated = False
        if self.torque_limits is not None:
            u, saturated = self.saturate(mem, u)
        self.record(mem, smp, u, saturated, xp_free, G, y_e, p_hat, qdot_hat, jumps, margin, z)
        return u.copy()

    def _begin(self, mem: LoopMemory, t: float, q_measured: ArrayLike) -> _Sample:
        """Validate (t, q) and fix the sample's times: the measurement's t_m (``delay``
        samples ago), the interval h_m since the last one and τ to the middle of the coming
        hold period."""
        q = self.model.check_configuration(q_measured, "q_measured")
        t = float(t)
        h = t - mem.t
        if not math.isfinite(t) or h < 0:
            raise ControllerError(
                f"step() needs increasing finite times: got t = {t} after {mem.t}"
            )
        if h > 0.0:
            mem.h = h
        if mem.times.maxlen != mem.delay + 1:
            d = mem.delay + 1
            mem.times, mem.applied, mem.clipped = deque(maxlen=d), deque(maxlen=d), deque(maxlen=d)
            mem.fast = deque(maxlen=d)
        mem.times.append(t)
        t_m = mem.times[0]  # when q was measured (``delay`` samples ago; the first sample before)
        h_m = 0.0 if mem.t_meas is None else t_m - mem.t_meas
        heun = h_m > 0.0 and mem.xp_free is not None and len(mem.applied) == mem.applied.maxlen
        return _Sample(  # t, t_m, h, h_m, τ (to t + h/2 from t_m), q, g, heun, suspend, compiled
            t, t_m, mem.h, h_m, (t - t_m) + 0.5 * mem.h, q, self.geometry(q), heun,
            heun and mem.clipped[0],  # the held torque was clipped: u_o = 0
            _kernels.compiled() and self.prediction != "exact",
        )  # fmt: skip

    def observer_update(self, mem: LoopMemory, smp: _Sample) -> tuple:
        """1. Heun's rule for (19)–(20) over the last measurement interval, then the flow
        margin at the sample: (x_p, margin, p̂, torque outputs or ``None``); the compiled
        kernel also returns the torque when no jump is due."""
        x = self.observer.x_p
        if smp.compiled:
            return self._compiled(mem, smp, x)
        obs = self.observer
        if smp.heun:
            update = self._plain_heun if self.scheme == "heun" else self._exponential_update
            x = update(mem, smp, x)
        p_hat = obs.estimate(x, obs.phi, smp.q)
        return x, obs.flow_margin(smp.g, p_hat, obs.phi), p_hat, None

    def jumps(
        self, mem: LoopMemory, smp: _Sample, x: Vector, p_hat: Vector
    ) -> tuple[Vector, int, float]:
        """2. The jump rule (19) at a sample outside C, repeated until strictly inside (p̂ is
        unchanged): (x_p⁺, jumps, the flow margin after them); φ is the observer's."""
        obs, g = self.observer, smp.g
        try:
            jumps = max(1, obs.jumps_to_flow_set(g, p_hat, obs.phi))
        except ControllerError as exc:
            if self.scheme == "exponential":  # φ does not limit the period: the loop's ζ may
                zeta = self.last.loop_stiffness if self.last is not None else 0.0
                if zeta > LOOP_STIFFNESS_THRESHOLD:
                    rates = self._rates(smp)
                    raise loop_too_long(rates, smp.h, "φ ran away") from exc
                if self.last is not None and smp.h > 0.0:  # a running loop, not the start
                    raise loop_ran_away(smp.t, smp.h, zeta, LOOP_STIFFNESS_THRESHOLD) from exc
                raise
            z, h_z = max((sampled_stiffness(g, obs.phi, smp.h), smp.h), mem.worst)
            if h_z > 0.0 and z > STIFFNESS_THRESHOLD:
                raise period_too_long(obs.kappa, g, h_z, z, "φ ran away") from exc
            raise
        x = obs.apply_jumps(x, smp.q, jumps)
        return x, jumps, obs.state_margin(g, x, smp.q, obs.phi)

    def torque(self, mem: LoopMemory, smp: _Sample) -> tuple:
        """3. The torque for the middle of the coming hold period and what the next sample
        needs, at the observer's state: (u, ẋ_p − G u, G, q̇̂, λ_max(D), ỹ_e), all at the
        sample but u (the compiled step kernel gives them with the observer update when no
        jump is due)."""
        if smp.compiled:  # after jumps: the law with the new (x_p, φ)
            return self._compiled(mem, smp, self.observer.x_p, torque_only=True)
        torque = self._plain_torque if self.scheme == "heun" else self._exponential_torque
        u, xp_free, G, qdot_hat, y_e = torque(mem, smp)
        return u, xp_free, G, qdot_hat, self._lambda_max_D(smp.g), y_e

    def _lambda_max_D(self, g: MomentumGeometry) -> float:
        """λ_max(D) at the geometry g: 0 undamped, d/λ_min(M) when D0 = d·I (D = d M⁻¹),
        else the largest of :meth:`_damping_modes`."""
        d = self.law.damping_scale
        if d is not None:
            return d / float(g.eigenvalues[0]) if d else 0.0
        return float(self._damping_modes(g)[0][-1])

    def _damping_modes(self, g: MomentumGeometry) -> tuple[Vector, Matrix, Matrix]:
        """D = T D0 T (12) = V diag(δ) Vᵀ at g, (δ, V, Vᵀ): with D0 = d·I, δ = d/λ(M) in M's
        eigenbasis (no eigendecomposition); else one symmetric eigendecomposition of D (δ
        ascending), kept for the sample (the implicit damping and λ_max(D) both need it)."""
        d = self.law.damping_scale
        if d is not None:
            return d / g.eigenvalues, cast(Matrix, g.U), cast(Matrix, g.Ut)
        if self._modes is not None and self._modes[0] is g:
            return self._modes[1]
        delta, V = symmetric_eigh(g.D)
        V = np.ascontiguousarray(V)
        modes = (delta, V, np.ascontiguousarray(V.T))
        self._modes = (g, modes)
        return modes

    def check_stiffness(
        self, mem: LoopMemory, smp: _Sample, u: Vector, jumps: int, lam_D: float
    ) -> float:
        """4. The stiffness number z = h·(φλ_max(T) + λ_max(D)): a non-finite torque or φ
        still jumping at z beyond :data:`STIFFNESS_LIMIT` raises
        :class:`~isstrack_pin.exceptions.SampledPeriodTooLongError`, z above
        :data:`STIFFNESS_THRESHOLD` warns once. Returns z."""
        obs, g, hp = self.observer, smp.g, smp.h
        self._lam_D = lam_D
        z = hp * (obs.phi * g.lambda_max_T + lam_D)
        if self.scheme == "exponential":  # z does not limit this scheme: ζ does (loop_health)
            if not np.isfinite(u).all():
                raise ControllerError(
                    f"the control law returned a non-finite torque at t = {smp.t:g} s"
                )
            return z
        mem.worst = max(mem.worst, (z, hp))
        if not np.isfinite(u).all():
            if z > STIFFNESS_THRESHOLD:
                raise period_too_long(obs.kappa, g, hp, z, "the torque is not finite")
            raise ControllerError(
                f"the control law returned a non-finite torque at t = {smp.t:g} s"
            )
        # runaway: z beyond Heun's limit while φ (which never decreases) keeps jumping
        mem.runaway = mem.runaway + (jumps > 0) if z > STIFFNESS_LIMIT else 0
        if mem.runaway >= _RUNAWAY_SAMPLES:
            raise period_too_long(obs.kappa, g, hp, z, f"φ = {obs.phi:.4g} still jumping")
        if z > STIFFNESS_THRESHOLD and not mem.warned:
            mem.warned = True
            warnings.warn(
                f"sample period h = {hp:g} s: the sampled-loop stiffness h·(φλ_max(T) + "
                f"λ_max(D)) = {z:.3g} exceeds {STIFFNESS_THRESHOLD:g} (φ = {obs.phi:.4g}, "
                f"λ_max(T) = {g.lambda_max_T:.4g}, λ_max(D) = {lam_D:.4g}); the loop may "
                "diverge. " + stiffness_advice(obs.kappa, g, hp, z),
                SampledLoopStiffnessWarning,
                stacklevel=5,  # check_stiffness ← _sample ← __call__ ← ctrl.step ← caller
            )
        return z

    def saturate(self, mem: LoopMemory, u: Vector) -> tuple[Vector, bool]:
        """5. The torque limits (set): (u clipped to ±limits, whether it was)."""
        lim = cast(Vector, self.torque_limits)  # called only with limits set
        if not np.any(np.abs(u) > lim):
            return u, False
        mem.saturated_samples += 1
        return np.clip(u, -lim, lim), True

    def record(
        self, mem: LoopMemory, smp: _Sample, u: Vector, saturated: bool, xp_free: Vector,
        G: Matrix, y_e: Vector, p_hat: Vector, qdot_hat: Vector, jumps: int, margin: float,
        z: float,
    ) -> None:  # fmt: skip
        """6. Keep what the next sample needs ((20) at this measurement without the torque:
        the held one is added over the interval) and the record :attr:`last`, with the
        loop's health (:meth:`loop_health`)."""
        zeta, gap = self.loop_health(mem, smp, qdot_hat)
        mem.xp_free, mem.G, mem.y_e = xp_free, G, y_e
        mem.applied.append(u)
        mem.clipped.append(saturated)
        mem.fast.append(self._fast_pending)
        mem.t, mem.t_meas, mem.geometry = smp.t, smp.t_m, smp.g
        mem.basis = (smp.g.X, cast(Matrix, smp.g.Ut)) if smp.g.X is not None else None
        self.last = SampledStep(  # t, p̂, q̇̂, φ, jumps, flow margin, stiffness, u, saturation
            smp.t, p_hat, qdot_hat, self.observer.phi, jumps, margin, z, u, saturated,
            mem.saturated_samples, zeta, gap,
        )  # fmt: skip

    def _rates(self, smp: _Sample) -> LoopRates:
        """The :class:`~.stiffness.LoopRates` that limit this scheme at the sample."""
        lam_D = self._lam_D if self._lam_D is not None else self._lambda_max_D(smp.g)
        return self._rates_at(smp.g.lambda_max_T, lam_D)

    def _rates_at(self, lam_T: float, lam_D: float) -> LoopRates:
        """The :class:`~.stiffness.LoopRates` at λ_max(T) and λ_max(D) (the step's own of the
        sample) with the current φ: :meth:`_rate_terms` named."""
        return LoopRates(*self._rate_terms(lam_T, lam_D))

    def _rate_terms(self, lam_T: float, lam_D: float) -> tuple[float, ...]:
        """:meth:`_rates_at` as a plain tuple (the loop monitor's, at every sample): the
        exponential scheme treats φ and the damping exactly, so their terms are 0 there."""
        gains = self.law.gains
        if self._bounds is None or self._bounds[0] is not gains:
            self._bounds = (gains, gain_bounds(gains))
        if self.scheme == "exponential":  # (φ = 0 and λ_max(D) = 0: those terms are 0)
            return rate_terms(lam_T, 0.0, self._bounds[1], 0.0)
        return rate_terms(lam_T, self.observer.phi, self._bounds[1], lam_D)

    def loop_health(self, mem: LoopMemory, smp: _Sample, qdot_hat: Vector) -> tuple[float, float]:
        """7. The prediction gap of this sample (0 until two samples) and :meth:`watch`."""
        gap = None
        if self.last is not None and mem.q_prev is not None:
            step = smp.h * self.last.qdot_hat
            moved = smp.q - mem.q_prev
            miss = moved - step
            gap = math.sqrt(float(miss.dot(miss))) / (
                math.sqrt(float(moved.dot(moved))) + math.sqrt(float(step.dot(step))) + 1e-300
            )
        lam_D = self._lam_D if self._lam_D is not None else self._lambda_max_D(smp.g)
        # watch ← loop_health ← record ← _sample ← __call__ ← ctrl.step ← the caller; the
        # memory keeps a copy of q (a driver may write the next measurement into the same array)
        return self.watch(mem, smp.t, smp.q.copy(), smp.h, smp.g.lambda_max_T, lam_D, gap, 7)

    def watch(
        self, mem: LoopMemory, t: float, q: Vector, hp: float, lam_T: float, lam_D: float,
        gap: float | None, stacklevel: int = 6,
    ) -> tuple[float, float]:  # fmt: skip
        """The whole-loop stiffness ζ (:func:`~isstrack_pin.control.stiffness.loop_rates`)
        and the prediction ``gap`` of this sample (``None`` before two samples), and the two
        warnings they give once per run: ζ above :data:`LOOP_STIFFNESS_THRESHOLD` dominated
        by a tracking gain (K_d, α·K_p, K_p; the observer's φ and the damping have the
        stiffness warning), and the gap averaged over ~:data:`_GAP_SAMPLES` samples above
        :data:`GAP_THRESHOLD` while ζ is above the threshold (the loop visibly does not
        resolve the motion). Returns (ζ, gap), (0, 0) at a zero period. ``stacklevel``: the
        warnings' (6 from the one-call path: watch ← _keep ← its __call__ ← __call__ ←
        ctrl.step ← the caller)."""
        if hp <= 0.0:
            return 0.0, 0.0
        terms = self._rate_terms(lam_T, lam_D)  # (a named tuple only when it warns)
        zeta = hp * sum(terms)
        if gap is None:
            gap = 0.0
        else:
            mem.gap += (gap - mem.gap) / _GAP_SAMPLES
            mem.gap_samples += 1
        mem.q_prev = q
        if hp * max(terms) > LOOP_STIFFNESS_THRESHOLD:
            rates = LoopRates(*terms)
            if not mem.loop_warned and rates.dominant in ("K_d", "alpha_K_p", "K_p"):
                mem.loop_warned = True
                warnings.warn(
                    f"sample period h = {hp:g} s: " + loop_advice(rates, hp),
                    SampledLoopStiffnessWarning,
                    stacklevel=stacklevel,
                )
            settled = mem.gap_samples > 2 * _GAP_SAMPLES  # past the observer's first transient
            if settled and mem.gap > GAP_THRESHOLD and not mem.health_warned:
                mem.health_warned = True
                warnings.warn(
                    f"the sampled loop does not resolve the motion at h = {hp:g} s: the "
                    f"measured q is {mem.gap:.2g} of the motion per period away from the q "
                    f"predicted one period earlier (averaged over {_GAP_SAMPLES} samples, "
                    f"t = {t:g} s); " + loop_advice(rates, hp),
                    SampledLoopHealthWarning,
                    stacklevel=stacklevel,
                )
        return zeta, gap

    # -- the plain path --------------------------------------------------------------------
    def _plain_heun(self, mem: LoopMemory, smp: _Sample, x: Vector) -> Vector:
        """Heun over the last measurement interval: q linear, u held, u_o at each point (or,
        with ``suspend``, u_o = 0: G u_o = −ỹ_e is taken out of both slopes)."""
        u_held, h_m, g = mem.applied[0], smp.h_m, smp.g
        f1 = mem.xp_free + cast(Matrix, mem.G).dot(u_held)
        if smp.suspend:
            f1 = f1 + mem.y_e
        x_pred = x + h_m * f1
        out_pred = self.law.step_output(smp.t_m, smp.q, x_pred, self.observer.phi, g)
        f2 = out_pred.xp_dot + self._G(g).dot(u_held - out_pred.u)
        if smp.suspend:
            f2 = f2 + out_pred.y_e
        return x + 0.5 * h_m * (f1 + f2)

    def _plain_torque(self, mem: LoopMemory, smp: _Sample) -> tuple:
        """(u at t_m + τ, ẋ_p − G u at the sample, G, q̇̂, ỹ_e at the sample), plain."""
        g, q, x, tau, phi = smp.g, smp.q, self.observer.x_p, smp.tau, self.observer.phi
        out = self.law.step_output(smp.t_m, q, x, phi, g, same_instant=True)  # as Heun's end point
        qdot_hat = self._qdot_hat(g, out)
        u = out.u
        if tau > 0.0:
            u = self._mid_output(mem, smp, x + tau * out.xp_dot, qdot_hat).u
        G = self._G(g)
        return u, out.xp_dot - G.dot(out.u), G, qdot_hat, out.y_e

    def _mid_output(
        self, mem: LoopMemory, smp: _Sample, x_mid: Vector, qdot_hat: Vector
    ) -> ControlOutput:
        """The law at the middle of the coming hold period, t_m + τ: at the predicted
        q + τq̇̂ and ``x_mid``, with the geometry there by :meth:`_mid_geometry`."""
        dq = smp.tau * qdot_hat
        g_mid = self._mid_geometry(mem, smp, dq)
        return self.law.step_output(smp.t_m + smp.tau, smp.q + dq, x_mid, self.observer.phi, g_mid)

    def _G(self, g: MomentumGeometry) -> Matrix:
        """G = T G0 (12) at g: T itself when G0 = I."""
        return g.T if self.law.unit_input else g.G

    def _input(self, g: MomentumGeometry, v: Vector) -> Vector:
        """G0 v at g (so that G v = T G0 v is one product with T): v itself when G0 = I."""
        return v if self.law.unit_input else g.terms.G0.dot(v)

    @staticmethod
    def _qdot_hat(g: MomentumGeometry, out: ControlOutput) -> Vector:
        """q̇̂ = Tp̂ (11) of a law output (the plain law's own)."""
        return out.qdot_hat if out.qdot_hat is not None else g.T.dot(out.p_hat)

    # -- the exponential scheme (plain) ------------------------------------------------------
    def _grad_p(self, out: ControlOutput) -> Vector:
        """∇_{p_e}H̃_e = p_e + αK_p(q_e + αp_e) (33) of a law output (the plain law's own)."""
        if out.grad_p is not None:
            return out.grad_p
        gains = self.law.gains
        return out.p_e + gains.alpha * (gains.K_p.dot(out.q_e + gains.alpha * out.p_e))

    def _exponential_flow(
        self, g: MomentumGeometry, out: ControlOutput, u_held: Vector, fast: Vector, suspend: bool
    ) -> Vector:
        """The observer's flow (20) over a held period at a law output: the held u, and u_o
        with its fast part −φT∇_{p_e}H̃_e replaced by the held Φ_h∇_{p_e}H̃_e the plant gets
        (``fast``); with ``suspend`` u_o = 0 (:mod:`.exponential`)."""
        if suspend:  # ẋ_p − G(u + u_o) + G u_held
            return out.xp_dot + g.T.dot(self._input(g, u_held - out.u - out.u_o))
        phi = self.observer.phi  # ẋ_p + G(u_held − u) − φT∇ + fast, G = T G0
        grad_p = self._grad_p(out)
        return out.xp_dot + g.T.dot(self._input(g, u_held - out.u) - phi * grad_p) + fast

    def _first_exponential_flow(self, mem: LoopMemory, smp: _Sample) -> Vector:
        """The observer's flow at the last measurement for the period just held: the free
        flow + G u_held (``suspend``: u_o = 0), else ẋ_p − G u − φT∇_{p_e}H̃_e there + G u_held
        + the held fast term (both kept in the memory's ``xp_free``/``y_e`` slots)."""
        u_held, G = mem.applied[0], cast(Matrix, mem.G)
        if smp.suspend:
            return cast(Vector, mem.y_e) + G.dot(u_held)
        return cast(Vector, mem.xp_free) + G.dot(u_held) + mem.fast[0]

    def _exponential_update(self, mem: LoopMemory, smp: _Sample, x: Vector) -> Vector:
        """ETD2RK over the last measurement interval (:mod:`.exponential`): the stiff part
        L = φT + D at the sample exact, the rest of the flow at both ends."""
        h_m, g, phi = smp.h_m, smp.g, self.observer.phi
        u_held, fast = mem.applied[0], mem.fast[0]
        f1 = self._first_exponential_flow(mem, smp)

        def flow_at_sample(xa: Vector) -> Vector:
            out = self.law.step_output(smp.t_m, smp.q, xa, phi, g)
            return self._exponential_flow(g, out, u_held, fast, smp.suspend)

        mu, V, Vt = stiff_basis(g, phi, self.law.damping_scale)
        return etd2_step(x, f1, flow_at_sample, mu, V, Vt, h_m)

    def _exponential_torque(self, mem: LoopMemory, smp: _Sample) -> tuple:
        """(u held from the sample, ẋ_p − G u − φT∇_{p_e}H̃_e at the sample, G, q̇̂, the free
        flow ẋ_p − G(u + u_o) at the sample): the law at t_m + τ from the state predicted
        with the damping implicit, its fast damping averaged over the hold
        (:func:`~.exponential.fast_hold_weights`); the held fast term goes to the memory."""
        g, q, x, tau, phi = smp.g, smp.q, self.observer.x_p, smp.tau, self.observer.phi
        out = self.law.step_output(smp.t_m, q, x, phi, g, same_instant=True)  # as ETD2's end point
        qdot_hat = self._qdot_hat(g, out)
        grad_p = self._grad_p(out)
        out_u = out
        if tau > 0.0:
            x_mid = x + tau * out.xp_dot
            if not self.law.undamped:  # −D∇_{p_e}H̃_e of dp̂/dt by implicit Euler over τ
                x_mid = x_mid + self._implicit_damping(g, grad_p, tau)
            out_u = self._mid_output(mem, smp, x_mid, qdot_hat)
        grad_mid = self._grad_p(out_u)
        U, Ut = cast(Matrix, g.U), cast(Matrix, g.Ut)  # M's eigenbasis (set by both builders)
        corr = U.dot(fast_hold_weights(phi / g.s, smp.h) * Ut.dot(grad_mid))
        G_inv = g.T_inv if self.law.unit_input else g.G_inv()
        u = out_u.u + G_inv.dot(corr)  # the held fast damping: Φ_h∇_{p_e}H̃_e instead of φT∇
        self._fast_pending = phi * g.T.dot(grad_mid) - corr  # Φ_h∇_{p_e}H̃_e
        base = out.xp_dot - g.T.dot(self._input(g, out.u) + phi * grad_p)  # ẋ_p − G u − φT∇
        free = out.xp_dot - g.T.dot(self._input(g, out.u + out.u_o))  # ẋ_p − G(u + u_o)
        return u, base, self._G(g), qdot_hat, free

    def _implicit_damping(self, g: MomentumGeometry, grad_p: Vector, tau: float) -> Vector:
        """τ(D∇ − (I + τD)⁻¹D∇) = τ²(I + τD)⁻¹D²∇, ∇ = ∇_{p_e}H̃_e, shape (n,): what implicit
        Euler over τ for the damping part −D∇ of dp̂/dt adds to the explicit x + τẋ_p; in D's
        eigenbasis (:meth:`_damping_modes`) the solve is diagonal: V diag(y²/(1 + y)) Vᵀ∇,
        y = τδ."""
        delta, V, Vt = self._damping_modes(g)
        y = tau * delta
        return V.dot(y * y / (1.0 + y) * Vt.dot(grad_p))

    def _mid_geometry(self, mem: LoopMemory, smp: _Sample, dq: Vector) -> MomentumGeometry:
        """The geometry at the predicted mid-period configuration q + δq, by
        ``geometry_prediction``: expanded to first order about the sample (∂T⁻¹/∂q
        extrapolated from the previous sample), the model's own, or the sample's."""
        g, tau = smp.g, smp.tau
        if self.prediction == "expand":
            dT = None
            if mem.geometry is not None and smp.h_m > 0.0:  # ∂T⁻¹/∂q extrapolated
                dT = g.dT_inv + (tau / smp.h_m) * (g.dT_inv - mem.geometry.dT_inv)
            return predicted_geometry(g, dq, self._potential_hessian(g.terms), dT)
        if self.prediction == "exact":
            return momentum_geometry(self.model, smp.q + dq)
        return g

    def _potential_hessian(self, terms: ModelTerms) -> Matrix:
        """∂∇V/∂q at the sample: from the model terms when the model gave it (the kinematic
        tree's kernel), else the model's :meth:`~RobotModel.potential_hessian`."""
        if terms.grad_V_jac is not None:
            return terms.grad_V_jac
        return self.model._potential_hessian(terms.q)

    # -- the compiled path -----------------------------------------------------------------
    def _compiled(self, mem: LoopMemory, smp: _Sample, x: Vector, torque_only: bool = False):
        """Heun, the flow margin (20) and, when no jump is due, the torque in one kernel call:
        (x_p, margin, p̂, torque outputs or ``None``). With ``torque_only`` (after jumps), the
        torque outputs of :func:`~isstrack_pin.kernels.sampled_step.torque_kernel` at ``x``."""
        law, obs, g, q, tau, h_m = self.law, self.observer, smp.g, smp.q, smp.tau, smp.h_m
        expand = self.prediction == "expand"
        X_prev, U_prev_t, extrapolate = g.X, g.Ut, 0.0
        if expand and h_m > 0.0 and tau > 0.0 and mem.basis is not None:
            X_prev, U_prev_t = mem.basis  # ∂T⁻¹/∂q extrapolated (either path kept it)
            extrapolate = tau / h_m
        Qd = law.trajectory.evaluate_stacked(smp.t_m, smp.t_m + max(tau, 0.0))  # q_d, q̇_d, q̈_d
        tm = g.terms
        if expand and tau > 0.0:
            H = self._potential_hessian(tm)
        else:
            H = np.zeros((q.shape[0], q.shape[0]))
        C, alpha, phi = law.constants(tm), law.gains.alpha, obs.phi
        mode = 0 if expand else 1
        if self.scheme == "exponential":
            return self._compiled_exponential(
                mem, smp, x, torque_only, Qd, H, C, X_prev, U_prev_t, extrapolate, mode
            )
        if torque_only:
            return _kernels.torque_kernel(
                g.X, g.factors, g.U, C, tm.G0, q, x, phi, alpha, law.undamped, law.unit_input,
                Qd, tm.grad_V, H, X_prev, U_prev_t, extrapolate, tau, mode,
            )  # fmt: skip
        heun, xp_free = smp.heun, x
        if heun:  # (20) without the torque at the last measurement; without G u_o if suspended
            free = cast(Vector, mem.xp_free)  # set at the last measurement
            xp_free = free + cast(Vector, mem.y_e) if smp.suspend else free
        r = _kernels.step_kernel(
            g.X, g.factors, g.s, g.U, C, tm.G0, q, x, phi, obs.kappa, alpha, law.undamped,
            law.unit_input, Qd, tm.grad_V, xp_free, mem.G if heun else g.T,
            mem.applied[0] if heun else x, h_m, heun, smp.suspend, H, X_prev, U_prev_t,
            extrapolate, tau, mode,
        )  # fmt: skip
        return r[0], r[1], r[2], r[4:] if r[3] else None

    def _compiled_exponential(
        self, mem: LoopMemory, smp: _Sample, x: Vector, torque_only: bool, Qd: np.ndarray,
        H: Matrix, C: np.ndarray, X_prev: np.ndarray, U_prev_t: Matrix | None, extrapolate: float,
        mode: int,
    ):  # fmt: skip
        """The exponential scheme's kernels (:func:`~isstrack_pin.kernels.sampled_step.
        exponential_step_kernel`, ``exponential_torque_kernel``), as :meth:`_compiled`."""
        law, obs, g, q, tau = self.law, self.observer, smp.g, smp.q, smp.tau
        tm, alpha, phi = g.terms, law.gains.alpha, obs.phi
        if torque_only:
            r = _kernels.exponential_torque_kernel(
                g.X, g.factors, g.U, g.s, C, tm.G0, q, x, phi, alpha, law.undamped,
                law.unit_input, Qd, tm.grad_V, H, X_prev, U_prev_t, extrapolate, tau, mode, smp.h,
            )  # fmt: skip
            self._fast_pending = r[6]
            return r[:6]
        update = smp.heun
        u_held = mem.applied[0] if update else x
        fast = mem.fast[0] if update else x
        f1 = self._first_exponential_flow(mem, smp) if update else x
        r = _kernels.exponential_step_kernel(
            g.X, g.factors, g.s, g.U, C, tm.G0, q, x, phi, obs.kappa, alpha, law.undamped,
            law.unit_input, Qd, tm.grad_V, f1, u_held, fast, smp.h_m, update, smp.suspend, H,
            X_prev, U_prev_t, extrapolate, tau, mode, smp.h,
        )  # fmt: skip
        if not r[3]:
            return r[0], r[1], r[2], None
        self._fast_pending = r[10]
        return r[0], r[1], r[2], r[4:10]

    def warm_up(self, t0: float, q0: Vector) -> None:
        """Run the compiled step's kernels once on a scratch copy of the loop state (two
        samples and, unless the sample is one kernel call, a torque after a jump), so that
        numba has loaded them before a real-time loop's first sample; the observer state, the
        loop memory and the record are restored."""
        obs = self.observer
        saved = (obs.x_p.copy(), obs.phi, self.memory, self.last)
        caught: list[warnings.WarningMessage] = []
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                self.memory = mem = LoopMemory(t0)
                self(t0, q0)
                self(t0 + 1e-3, q0)
                if self._one_call is None:  # (the one-call kernel jumps in the same call)
                    smp = self._begin(mem, t0 + 2e-3, q0)
                    self._compiled(mem, smp, obs.x_p, torque_only=True)
        except Exception as exc:  # a scratch run: the first real sample raises instead
            if is_interrupt(exc):  # Ctrl-C inside numba's loading arrives as a SystemError
                raise
        finally:
            x_p, phi, self.memory, self.last = saved
            obs.set_state(x_p, phi)
        for w in caught:  # the scratch run's warnings are its own, but a first use's compiling
            if issubclass(w.category, CompilingKernelsWarning):  # announcement is the user's
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
