"""The ISS tracking controller of section 4: feed-forward (29), KPES (32), interconnection (39).

The controller's inputs are the time t and the measured configuration q; its internal state
is the observer's (x_p, φ). It never receives the plant's velocity or momentum. It puts
together the law (:mod:`isstrack_pin.control.law`), the observer
(:mod:`isstrack_pin.control.observer`), their gains (:mod:`isstrack_pin.control.gains`) and,
for a real control loop, the sampled step (:mod:`isstrack_pin.control.sampled_step`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels as _kernels
from .._validation import Vector, as_vector
from ..geometry.momentum import MomentumGeometry
from ..geometry.tree_geometry import PendingGeometry, geometry_at
from ..models.base import ModelTerms, RobotModel
from ..trajectories import Trajectory, as_trajectory
from .gains import TrackingGains
from .interface import PositionFeedbackController
from .law import ControlOutput, TrackingLaw
from .observer import HybridMomentumObserver
from .sampled_step import DEFAULT_SCHEME, SampledDataStep, SampledStep
from .stiffness import LoopRates, gain_bounds, loop_rates
from .torque_limits import controller_torque_limits

__all__ = ["ControlOutput", "ISSTrackingController", "TrackingGains"]


class ISSTrackingController(PositionFeedbackController):
    """Position-only ISS tracking controller (Proposition 4) for a model and a reference.

    Args:
        model: the controller's model of the robot (may differ from the simulated plant).
        trajectory: the reference q_d(t) (a :class:`Trajectory` or a callable of t).
        alpha: α > 0 of the kinetic-potential energy shaping (32).
        K_p, K_d: positive-definite gains (scalars, diagonals or matrices).
        kappa: observer gain κ > 0 (19).
        torque_limits: optional |u| limits of :meth:`step`'s output: None, ``"urdf"`` (the
            URDF effort limits) or numbers (N·m or N), clipped element-wise. Saturated samples
            are counted in :attr:`last`. Over a hold period whose torque was clipped the
            observer integrates the clipped torque and **u_o (39) is suspended** (u_o = 0):
            Proposition 4 assumes the commanded torque is applied, and with a clipped one the
            interconnection input would pump the estimation error (on the 2-link arm with
            limits [5, 2] N·m, ‖p̂ − p‖ reached 31 within 1 s with u_o kept). What remains
            guaranteed is Proposition 1(c): the observer alone, with u_o = 0 and the applied
            torque as its input, is ISS, so while saturated ‖p̃‖ decays at the rate κ/2, as in
            (23), whatever the demand; once no joint saturates, (39) is back on and Proposition
            4 holds from the state reached then. Tracking during saturation is not guaranteed
            (the tracking error of (30) is then driven by the clipped part of u). Limits act in
            :meth:`step` only: the continuous-time simulators refuse a controller with limits.
        geometry_prediction: how :meth:`step` gets the geometry at the predicted
            mid-period configuration: ``"expand"`` (first order about the sample, one
            model evaluation per step), ``"exact"`` (a second evaluation) or ``"sample"``
            (the sample's geometry).
        sampled_scheme: how :meth:`step` advances the observer and holds the torque:
            ``"heun"`` (Heun's rule and the mid-period torque; stable while
            h·(φλ_max(T) + λ_max(D)) < 2; compiled) or ``"exponential"`` (the stiff part
            φT + D exact and the fast damping of the hold averaged: stable at every period for
            every κ and damping, see :mod:`~isstrack_pin.control.exponential`; plain numpy).
        measurement_delay: whole samples between the measurement of q and the :meth:`step`
            call that receives it (a known loop delay). The observer then runs on the
            measurement times and the torque is predicted over the delay plus half a period.
    """

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory | Any,
        *,
        alpha: float = 0.1,
        K_p: ArrayLike = 6.0,
        K_d: ArrayLike = 10.0,
        kappa: float = 1.0,
        torque_limits: ArrayLike | str | None = None,
        geometry_prediction: str = "expand",
        measurement_delay: int = 0,
        sampled_scheme: str = DEFAULT_SCHEME,
    ) -> None:
        self.model = model
        self.nv = model.nv
        self.n_states = model.nv
        self.trajectory = as_trajectory(trajectory, model.nv)
        gains = TrackingGains.create(model.nv, alpha, K_p, K_d, kappa)
        self.law = TrackingLaw(model, self.trajectory, gains)
        self.observer = HybridMomentumObserver(gains)  # κ read from the gains: stored once
        self.observer.set_state(np.zeros(self.nv), 0.0)
        self._cache_key: bytes | None = None
        self._cache_geom: MomentumGeometry | PendingGeometry | None = None
        self._cache_key2: bytes | None = None
        self._cache_geom2: MomentumGeometry | PendingGeometry | None = None
        self.sampled = SampledDataStep(
            model,
            self.law,
            self.observer,
            self.geometry,
            prediction=geometry_prediction,
            delay=measurement_delay,
            scheme=sampled_scheme,
            torque_limits=controller_torque_limits(model, torque_limits),
        )

    # -- the parts' state, seen from the controller ------------------------------------------
    @property
    def gains(self) -> TrackingGains:
        """α, K_p, K_d of the law (32) and κ of the observer (19)."""
        return self.law.gains

    @property
    def phi(self) -> float:
        """The observer's jump state φ."""
        return self.observer.phi

    @phi.setter
    def phi(self, value: float) -> None:
        self.observer.set_state(phi=value)

    @property
    def x_p(self) -> Vector:
        """The observer's flow state x_p after the last :meth:`step` (or :meth:`reset`)."""
        return self.observer.x_p

    @property
    def last(self) -> SampledStep | None:
        """The record of the last :meth:`step` (``None`` before the first)."""
        return self.sampled.last

    @property
    def torque_limits(self) -> Vector | None:
        """|u| limits of :meth:`step`'s output, shape (n,), or None (validated numbers; set
        it with :func:`~isstrack_pin.control.torque_limits.controller_torque_limits`)."""
        return self.sampled.torque_limits

    @torque_limits.setter
    def torque_limits(self, limits: Vector | None) -> None:
        self.sampled.torque_limits = limits

    @property
    def geometry_prediction(self) -> str:
        """How :meth:`step` gets the geometry at the predicted mid-period configuration."""
        return self.sampled.prediction

    @property
    def measurement_delay(self) -> int:
        """Whole samples between a measurement and the :meth:`step` call that receives it
        (takes effect at :meth:`reset`)."""
        return self.sampled.delay

    @measurement_delay.setter
    def measurement_delay(self, delay: int) -> None:
        self.sampled.delay = int(delay)

    def loop_rates(self, q: ArrayLike) -> LoopRates:
        """The rates (1/s) at which a held torque acts on the fastest modes at q with the
        current φ, by the gain responsible (:func:`~isstrack_pin.control.stiffness.loop_rates`;
        times the sample period: the whole-loop stiffness ζ of ``last.loop_stiffness``)."""
        g = self.geometry(self.model.check_configuration(q))
        lam_D = 0.0 if self.law.undamped else g.lambda_max_D
        return loop_rates(g, self.observer.phi, gain_bounds(self.gains), lam_D)

    # -- geometry, computed once per configuration ---------------------------------------
    def geometry(self, q: Vector) -> MomentumGeometry:
        """The momentum geometry at q (a finite float64 vector of shape (n,), as the simulator
        and :meth:`step` pass it), kept for the last two configurations (a solver alternates
        between a state and its trial steps)."""
        key = q.tobytes()
        if key == self._cache_key:
            g = self._cache_geom
        elif key == self._cache_key2:
            self._cache_key, self._cache_key2 = key, self._cache_key
            self._cache_geom, self._cache_geom2 = self._cache_geom2, self._cache_geom
            g = self._cache_geom
        else:
            g = geometry_at(self.model, q)
            self._cache_key2, self._cache_geom2 = self._cache_key, self._cache_geom
            self._cache_key, self._cache_geom = key, g
        if type(g) is PendingGeometry:  # (kept by the simulator's one-call flow)
            g = self._cache_geom = g.materialize()
        return g  # type: ignore[return-value]

    def has_geometry(self, key: bytes) -> bool:
        """Whether :meth:`geometry` keeps the geometry at the q whose ``q.tobytes()`` is key."""
        return key == self._cache_key or key == self._cache_key2

    def keep_geometry(self, key: bytes, g: MomentumGeometry | PendingGeometry) -> None:
        """Keep g, computed elsewhere at the q whose ``q.tobytes()`` is key (the simulator's
        one-call flow), as :meth:`geometry` keeps the ones it computes: the newest of two. A
        :class:`~isstrack_pin.geometry.tree_geometry.PendingGeometry` becomes a geometry when
        it is first asked for; :meth:`drop_geometry` must be called before its arrays are
        reused."""
        self._cache_key2, self._cache_geom2 = self._cache_key, self._cache_geom
        self._cache_key, self._cache_geom = key, g

    def drop_geometry(self, g: PendingGeometry) -> None:
        """Forget g if it is kept (its arrays are about to be written again)."""
        if self._cache_geom is g:
            self._cache_key, self._cache_geom = self._cache_key2, self._cache_geom2
            self._cache_key2 = self._cache_geom2 = None
        elif self._cache_geom2 is g:
            self._cache_key2 = self._cache_geom2 = None

    def cached_terms(self, q: Vector) -> ModelTerms | None:
        """The model terms at q if a cached geometry is at exactly this q, else ``None``."""
        key = q.tobytes()
        if key == self._cache_key:
            g = self._cache_geom
            if type(g) is PendingGeometry:
                g = self._cache_geom = g.materialize()
            return g.terms  # type: ignore[union-attr]
        if key == self._cache_key2:
            g = self._cache_geom2
            if type(g) is PendingGeometry:
                g = self._cache_geom2 = g.materialize()
            return g.terms  # type: ignore[union-attr]
        return None

    # -- PositionFeedbackController -------------------------------------------------------
    def reset(
        self,
        t0: float,
        q0: ArrayLike,
        *,
        p_hat0: ArrayLike | None = None,
        phi0: float | None = None,
        warm_up: bool = True,
    ) -> Vector:
        """Initial observer state from p̂(0) (default 0): φ(0) the smallest multiple of κ in C
        (or ``phi0``), x_p(0) = p̂(0) − φ(0)q(0).

        With the compiled kernels and ``warm_up``, this also loads the ones :meth:`step` uses
        (numba loads each on its first call, 10–120 ms), so that the first sample of a
        real-time loop meets its deadline; the state it returns is not affected. The initial
        state is then one evaluation by the plain forms (:func:`~isstrack_pin.kernels.plain`,
        about a millisecond), since loading the general path's kernels for it would cost a
        fresh process about 0.1 s that a loop whose sample is one compiled call never needs.
        The continuous-time simulators, which do not call :meth:`step`, pass
        ``warm_up=False``: the initial state then comes from the geometry their first
        evaluation shares (:meth:`geometry`)."""
        q0 = self.model.check_configuration(q0, "q0")
        p_hat0 = np.zeros(self.nv) if p_hat0 is None else as_vector(p_hat0, self.nv, "p_hat0")
        if warm_up:
            with _kernels.plain():  # (not through self.geometry: its cache serves the kernels)
                x_p = self.observer.reset(geometry_at(self.model, q0), q0, p_hat0, phi0)
        else:
            x_p = self.observer.reset(self.geometry(q0), q0, p_hat0, phi0)
        self.sampled.reset(float(t0))
        if warm_up and _kernels.compiled():  # load step()'s kernels now, not at t0
            self.sampled.warm_up(float(t0), q0)
        return x_p.copy()

    def step(self, t: float, q_measured: ArrayLike) -> Vector:
        """Sampled-data form for a real control loop: the torque to hold from sample (t, q).

        Call :meth:`reset` first, then once per sample with increasing t; the record of the
        sample is :attr:`last` (a :class:`~isstrack_pin.control.sampled_step.SampledStep`).

        Second-order scheme (period h = t − t_prev):

        1. **Observer flow over the last period** (19)–(20) by Heun's rule, with the measured
           q taken as linear between the two samples, u at the value that was actually held
           (after saturation) and u_o (39) evaluated at each point (u_o = 0 over a period
           whose torque was clipped, see ``torque_limits``): ẋ_p at the previous sample is
           kept from the last call, the predictor x_p + hẋ_p gives ẋ_p at (t, q).
        2. **Jump rule at the sample**: if (x_p, φ, q) ∉ C, x_p⁺ = x_p − κq, φ⁺ = φ + κ,
           repeated until the state is strictly inside C (p̂ is unchanged). This also applies
           (19) at the first sample when the initial state is outside C (e.g. ``phi0=0``).
        3. **Torque for the middle of the coming hold period**: the law (29), (32), (39) at
           t + h/2 from the observer's own prediction q + (h/2)T p̂ (q̇̂ = T p̂) and
           x_p + (h/2)ẋ_p, with the geometry there to first order about the sample
           (``geometry_prediction``). A held torque acts like its mid-period value to O(h²),
           so the loop matches the continuous one to second order in h. With a known
           ``measurement_delay`` of d samples, steps 1–2 run on the measurement times and the
           prediction reaches over d·h + h/2.

        Consistency with (19)–(20): between samples only the flow is integrated, with the
        input the plant really received; jumps happen only at samples, where the flow set is
        checked on the same (q, p̂) the law uses, and they leave p̂ (hence the law) unchanged,
        as in continuous time. The sample period must keep the stiffness
        h·(φλ_max(T) + λ_max(D)) (:attr:`last` ``.stiffness``) small: above
        :data:`~isstrack_pin.control.stiffness.STIFFNESS_THRESHOLD` the call warns once with
        the largest κ that would keep it under; a loop that diverges because of it raises
        :class:`~isstrack_pin.exceptions.SampledPeriodTooLongError`.

        Cost: one model evaluation at the sample (plus ∂∇V/∂q), three law evaluations and
        one flow-set test. With the compiled kernels and the default scheme on a kinematic
        tree (any URDF or MJCF arm, or one in the paper's angles), the whole sample is one
        compiled call (:mod:`isstrack_pin.control.compiled_sample`): about 48 µs on a Panda
        on the two-core AMD host (docs/speed.md); otherwise the model evaluation and one
        kernel call (two at a sample with jumps).
        """
        return self.sampled(t, q_measured)

    def output(
        self, t: float, q: Vector, x_p: Vector, geometry: MomentumGeometry | None = None
    ) -> ControlOutput:
        """The control law at (t, q) with observer state (x_p, self.phi).

        ``q`` and ``x_p`` are finite float64 vectors of shape (n,) (the simulator and
        :meth:`step` validate at their boundary). ``geometry`` is the momentum geometry at q
        if the caller already has it (e.g. evaluating at a predicted configuration); default:
        computed here (once per configuration, cached).
        """
        g = self.geometry(q) if geometry is None else geometry
        return self.law.output(t, q, x_p, self.observer.phi, g)

    def evaluate(self, t: float, q: Vector, x_c: Vector) -> tuple[Vector, Vector]:
        """(u, ẋ_p) at (t, q, x_p) without the rest of :class:`ControlOutput`."""
        return self.law.evaluate(t, q, x_c, self.observer.phi, self.geometry(q))

    def flow_margin(self, t: float, q: Vector, x_c: Vector) -> float:
        """λ_min(φT − symm S̄(q, p̂)) − κ (20) at the measured q (the observer's)."""
        obs = self.observer
        return obs.state_margin(self.geometry(q), x_c, q, obs.phi)

    def jump(self, t: float, q: Vector, x_c: Vector) -> tuple[Vector, int]:
        """Jump (19) k ≥ 1 times, until the state is strictly inside C again (p̂ is
        unchanged): returns (x_p⁺, k)."""
        obs = self.observer
        k = max(1, self.jumps_needed(t, q, x_c))
        return obs.apply_jumps(x_c, q, k), k

    def jumps_needed(self, t: float, q: Vector, x_c: Vector) -> int:
        """How many jumps (19) put the state strictly inside C (0 if it is already)."""
        obs = self.observer
        return obs.jumps_to_flow_set(self.geometry(q), obs.estimate(x_c, obs.phi, q), obs.phi)

    @property
    def is_hybrid(self) -> bool:
        return True

    def diagnostics(self, t: float, q: Vector, x_c: Vector) -> dict[str, Any]:
        out = self.output(t, q, x_c)
        return {"u": out.u, "p_hat": out.p_hat, "u_o": out.u_o, "H_e": out.H_e, "q_d": out.q_d}

    def discrete_state(self) -> dict[str, Any]:
        return {"phi": self.observer.phi}

    def set_discrete_state(self, state: dict[str, Any]) -> None:
        self.observer.set_state(phi=float(state["phi"]))

    # -- analysis helpers (storage functions need the true momentum, so they live outside) -
    @property
    def sampled_state(self) -> Vector:
        """x_p after the last :meth:`step` (a copy, for logging)."""
        return self.observer.x_p.copy()

    def velocity_estimate(self, q: Vector, x_p: Vector) -> Vector:
        """q̇̂ = T(q)p̂ (the observer used as a velocity estimator)."""
        obs = self.observer
        return obs.velocity_estimate(self.geometry(q), obs.estimate(x_p, obs.phi, q))
