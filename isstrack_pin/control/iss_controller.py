"""The ISS tracking controller of section 4: feed-forward (29), KPES (32), interconnection (39).

The controller's inputs are the time t and the measured configuration q; its internal state
is the observer's (x_p, φ). It never receives the plant's velocity or momentum.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels as _kernels
from .._validation import Matrix, Vector, as_positive, as_spd_gain, as_vector
from ..exceptions import ControllerError
from ..geometry.momentum import MomentumGeometry, geometry_at, symmetric_eigvalsh
from ..models.base import ModelTerms, RobotModel
from ..trajectories import Trajectory, as_trajectory
from .interface import PositionFeedbackController
from .observer import HybridMomentumObserver
from .sampled_step import LoopMemory, advance_sample, warm_up_step
from .sampled_support import (
    GEOMETRY_PREDICTIONS,
    SampledStep,
    controller_torque_limits,
    potential_hessian_function,
)

__all__ = ["ControlOutput", "ISSTrackingController", "TrackingGains"]


@dataclass(frozen=True)
class TrackingGains:
    """Gains of the KPES law (32) and the observer (19): α > 0, K_p, K_d > 0 (n, n), κ > 0."""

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


@dataclass(frozen=True)
class ControlOutput:
    """Everything the control law computes at one instant (shapes (n,) unless noted)."""

    u: Vector  # applied input, (29) with v from (32)
    u_o: Vector  # observer input −G⁻¹ỹ_e (39)
    xp_dot: Vector  # observer flow (20)
    p_hat: Vector  # momentum estimate (19)
    p_d: Vector  # target momentum T⁻¹q̇_d (27)
    q_d: Vector  # reference q_d(t) (7)
    q_e: Vector  # q − q_d (25)
    p_e: Vector  # p̂ − p_d (28)
    y_e: Vector  # passive output ỹ_e (33)
    H_e: float  # H̃_e (33)
    geometry: MomentumGeometry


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
    ) -> None:
        self.model = model
        self.nv = model.nv
        self.n_states = model.nv
        self.trajectory = as_trajectory(trajectory, model.nv)
        self.gains = TrackingGains.create(model.nv, alpha, K_p, K_d, kappa)
        self.observer = HybridMomentumObserver(self.gains.kappa)
        self.phi = 0.0
        self.x_p = np.zeros(self.nv)
        self._cache_key: bytes | None = None
        self._cache_geom: MomentumGeometry | None = None
        self._cache_key2: bytes | None = None
        self._cache_geom2: MomentumGeometry | None = None
        constant = model.constant_input_and_damping()
        # constant D0 = 0 and G0 = I (most URDF robots) skip their products in the law
        self._undamped = constant is not None and not np.any(constant[1])
        self._unit_input = constant is not None and np.array_equal(constant[0], np.eye(self.nv))
        # D0 and G0⁻¹ when constant, stacked with the gains for the compiled law (_constants)
        self._DG = None if constant is None else (constant[1], np.linalg.inv(constant[0]))
        self._stacked: tuple[TrackingGains, np.ndarray] | None = None
        self.torque_limits = controller_torque_limits(model, torque_limits)
        if geometry_prediction not in GEOMETRY_PREDICTIONS:
            raise ControllerError(
                f"geometry_prediction must be one of {GEOMETRY_PREDICTIONS}, "
                f"got {geometry_prediction!r}"
            )
        self.geometry_prediction = geometry_prediction
        self._grad_V_jac = potential_hessian_function(model)  # ∂∇V/∂q, for step()
        if int(measurement_delay) != measurement_delay or measurement_delay < 0:
            raise ControllerError(
                f"measurement_delay must be a whole number ≥ 0, got {measurement_delay!r}"
            )
        self.measurement_delay = int(measurement_delay)
        self.last: SampledStep | None = None  # what step() logs at the last sample
        self._loop: LoopMemory | None = None

    # -- geometry, computed once per configuration ---------------------------------------
    def geometry(self, q: Vector) -> MomentumGeometry:
        """The momentum geometry at q (a finite float64 vector of shape (n,), as the simulator
        and :meth:`step` pass it), kept for the last two configurations (a solver alternates
        between a state and its trial steps)."""
        key = q.tobytes()
        if key == self._cache_key:
            return self._cache_geom  # type: ignore[return-value]
        if key == self._cache_key2:
            self._cache_key, self._cache_key2 = key, self._cache_key
            self._cache_geom, self._cache_geom2 = self._cache_geom2, self._cache_geom
            return self._cache_geom  # type: ignore[return-value]
        g = geometry_at(self.model, q)
        self._cache_key2, self._cache_geom2 = self._cache_key, self._cache_geom
        self._cache_key, self._cache_geom = key, g
        return g

    def cached_terms(self, q: Vector) -> ModelTerms | None:
        """The model terms at q if a cached geometry is at exactly this q, else ``None``."""
        key = q.tobytes()
        if key == self._cache_key:
            return self._cache_geom.terms  # type: ignore[union-attr]
        if key == self._cache_key2:
            return self._cache_geom2.terms  # type: ignore[union-attr]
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
        (numba loads each on its first call, tens of milliseconds), so that the first sample
        of a real-time loop meets its deadline; the state it returns is not affected. The
        continuous-time simulators, which do not call :meth:`step`, pass ``warm_up=False``."""
        q0 = self.model.check_configuration(q0, "q0")
        p_hat0 = np.zeros(self.nv) if p_hat0 is None else as_vector(p_hat0, self.nv, "p_hat0")
        if phi0 is None:
            self.x_p, self.phi = self.observer.initial_state(self.geometry(q0), p_hat0, q0)
        else:
            self.phi = float(phi0)
            if not np.isfinite(self.phi) or self.phi < 0:
                raise ControllerError(f"phi0 must be finite and non-negative, got {phi0!r}")
            self.x_p = p_hat0 - self.phi * q0
        self._loop, self.last = LoopMemory(float(t0), delay=self.measurement_delay), None
        if warm_up and self.geometry(q0).X is not None:  # load step()'s kernels now, not at t0
            warm_up_step(self, float(t0), q0)
        return self.x_p.copy()

    def step(self, t: float, q_measured: ArrayLike) -> Vector:
        """Sampled-data form for a real control loop: the torque to hold from sample (t, q).

        Call :meth:`reset` first, then once per sample with increasing t; the record of the
        sample is :attr:`last` (a :class:`~isstrack_pin.control.sampled_support.SampledStep`).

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
        :data:`~isstrack_pin.control.sampled_support.STIFFNESS_THRESHOLD` the call warns once with
        the largest κ that would keep it under; a loop that diverges because of it raises
        :class:`~isstrack_pin.exceptions.SampledPeriodTooLongError`.

        Cost: one model evaluation at the sample (plus ∂∇V/∂q), three law evaluations and
        one flow-set test; with the compiled kernels, all but the model evaluation in one call
        (:mod:`isstrack_pin.control.sampled_step`), about 52 µs on a Panda (docs/speed.md).
        """
        return advance_sample(self, t, q_measured)

    def output(
        self, t: float, q: Vector, x_p: Vector, geometry: MomentumGeometry | None = None
    ) -> ControlOutput:
        """The control law at (t, q) with observer state (x_p, self.phi).

        ``q`` and ``x_p`` are finite float64 vectors of shape (n,) (the simulator and
        :meth:`step` validate at their boundary). ``geometry`` is the momentum geometry at q
        if the caller already has it (e.g. the sampled-data scheme evaluating at a predicted
        configuration); default: computed here (once per configuration, cached).
        """
        g = self.geometry(q) if geometry is None else geometry
        return ControlOutput(*self._law(t, q, x_p, g, True), g)

    def _law(self, t: float, q: Vector, x_p: Vector, g: MomentumGeometry, full: bool) -> tuple:
        """(u, xp_dot) or, with ``full``, every field of :class:`ControlOutput` but the geometry.

        (29), (32), (33), (39) and (20) rearranged so that the shared products are formed
        once: with ∇_{p_e}H̃_e = p_e + αz, the terms T∇V cancel in ẋ_p and
        α z − p_d = ∇_{p_e}H̃_e − p̂ (tested against :mod:`isstrack_pin.geometry.reference` to 1e-12).
        """
        gains, phi = self.gains, self.phi
        a = gains.alpha
        if g.X is not None:  # the compiled kernels (geometry in M's eigenbasis)
            tm = g.terms
            C = self._constants(tm)
            Qd = self.trajectory.evaluate_stacked(t)  # rows q_d, q̇_d, q̈_d
            r = _kernels.law_kernel(
                g.X, g.factors, C, q, x_p, Qd, tm.grad_V, phi, a, self._undamped,
                self._unit_input,
            )  # fmt: skip
            if not full:
                return r[0], r[2]
            return r[0], r[1], r[2], r[3], r[4], Qd[0], r[5], r[6], r[7], float(r[8, 0])
        qd, qd_dot, qd_ddot = self.trajectory.evaluate(t)
        T, T_inv = g.T, g.T_inv
        p_hat = x_p + phi * q  # (19)
        p_d = T_inv @ qd_dot  # (27)
        p_e = p_hat - p_d
        q_e = q - qd
        s = q_e + a * p_e
        z = gains.K_p @ s  # ∇_{q_e} V_d (36)
        grad_p = p_e + a * z  # ∇_{p_e} H̃_e
        w = T @ p_hat  # q̇̂
        Ad_T = g.A_T(qd_dot)  # (∂p_d/∂q)ᵀ = A(q, q̇_d)ᵀ (27), (15)
        Ap_T = g.A_T(p_hat)
        SD = T @ (Ap_T - Ap_T.T) @ T  # S(q, p̂) (16) ...
        if not self._undamped:
            SD -= g.D  # ... − D
        SD_g = SD @ grad_p
        # the part shared by ẋ_p (20) and G(u + u_o) (29) with the KPES v of (32)
        common = SD_g - T @ z - gains.K_d @ grad_p + Ad_T.T @ w + T_inv @ qd_ddot
        xp_dot = common - phi * w
        force = common - SD @ p_hat + g.T_grad_V  # G(u + u_o)
        y_e = T @ (Ad_T @ grad_p - z - phi * grad_p)  # (33)
        if self._unit_input:
            u_o, u = -(T_inv @ y_e), T_inv @ (force + y_e)  # (39), (29) with G⁻¹ = T⁻¹
        else:
            G_inv = g.G_inv()
            u_o, u = -(G_inv @ y_e), G_inv @ (force + y_e)
        if not full:
            return u, xp_dot
        H_e = 0.5 * float(p_e @ p_e + s @ z)  # (33)
        return u, u_o, xp_dot, p_hat, p_d, qd, q_e, p_e, y_e, H_e

    def _constants(self, terms: ModelTerms) -> np.ndarray:
        """[D0, G0⁻¹, K_p, K_d], shape (4, n, n): kept while the model's D0, G0 are constant
        and the gains object is the same."""
        gains = self.gains
        if self._DG is None:
            return np.stack([terms.D0, terms.G0_inv, gains.K_p, gains.K_d])
        if self._stacked is None or self._stacked[0] is not gains:
            self._stacked = (gains, np.stack([*self._DG, gains.K_p, gains.K_d]))
        return self._stacked[1]

    def evaluate(self, t: float, q: Vector, x_c: Vector) -> tuple[Vector, Vector]:
        """(u, ẋ_p) at (t, q, x_p) without the rest of :class:`ControlOutput`."""
        return self._law(t, q, x_c, self.geometry(q), False)

    def flow_margin(self, t: float, q: Vector, x_c: Vector) -> float:
        """λ_min(φT − symm S̄(q, p̂)) − κ (20) at the measured q."""
        phi = self.phi
        g = self.geometry(q)
        if g.X is not None:  # the compiled kernels
            return _kernels.flow_margin_kernel(g.X, g.factors, g.s, x_c, q, phi, self.gains.kappa)
        damping2 = g.flow_damping(x_c + phi * q, phi)
        return 0.5 * float(symmetric_eigvalsh(damping2)[0]) - self.gains.kappa

    def jump(self, t: float, q: Vector, x_c: Vector) -> tuple[Vector, int]:
        """Jump (19) k ≥ 1 times, until the state is strictly inside C again (p̂ is
        unchanged): returns (x_p⁺, k)."""
        g = self.geometry(q)
        k = max(1, self.observer.jumps_to_flow_set(g, x_c + self.phi * q, self.phi))
        self.phi += k * self.gains.kappa
        return x_c - k * self.gains.kappa * q, k

    def jumps_needed(self, t: float, q: Vector, x_c: Vector) -> int:
        """How many jumps (19) put the state strictly inside C (0 if it is already)."""
        return self.observer.jumps_to_flow_set(self.geometry(q), x_c + self.phi * q, self.phi)

    @property
    def is_hybrid(self) -> bool:
        return True

    def diagnostics(self, t: float, q: Vector, x_c: Vector) -> dict[str, Any]:
        out = self.output(t, q, x_c)
        return {"u": out.u, "p_hat": out.p_hat, "u_o": out.u_o, "H_e": out.H_e, "q_d": out.q_d}

    def discrete_state(self) -> dict[str, Any]:
        return {"phi": self.phi}

    def set_discrete_state(self, state: dict[str, Any]) -> None:
        self.phi = float(state["phi"])

    # -- analysis helpers (storage functions need the true momentum, so they live outside) -
    @property
    def sampled_state(self) -> Vector:
        """x_p after the last :meth:`step` (a copy, for logging)."""
        return self.x_p.copy()

    def velocity_estimate(self, q: Vector, x_p: Vector) -> Vector:
        """q̇̂ = T(q)p̂ (the observer used as a velocity estimator)."""
        g = self.geometry(q)
        return self.observer.velocity_estimate(g, x_p + self.phi * q)
