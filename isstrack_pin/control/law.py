"""The ISS tracking law of section 4: feed-forward (29), KPES (32), passive output and storage
(33), interconnection (39), with the observer flow (20) it drives.

:func:`tracking_law` is the plain numpy form, for one configuration or a batch (a leading axis
N on q, x_p, φ, the reference and the geometry: the recorder's samples); its compiled twin is
:func:`isstrack_pin.kernels.law.law_kernel`. :class:`TrackingLaw` holds what the law needs
besides the state (the reference, the gains, the model's constant D0 and G0) and runs the
compiled twin when :func:`isstrack_pin.kernels.compiled`, the plain form otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple, cast

import numpy as np

from .. import kernels as _kernels
from .._validation import Matrix, Vector
from ..geometry.linalg import dot, matvec
from ..geometry.momentum import MomentumGeometry
from ..models.base import ModelTerms, RobotModel
from ..trajectories import Trajectory
from ..trajectories.sinusoid import kernel_reference
from .gains import TrackingGains

__all__ = ["ControlOutput", "TrackingLaw", "reference_terms", "tracking_law"]


class ControlOutput(NamedTuple):
    """Everything the control law computes at one instant (shapes (n,) unless noted; a batch
    has a leading axis N on each, H_e of shape (N,)). A named tuple: built at every
    evaluation, it costs a fraction of a frozen dataclass's field-by-field ``__init__``."""

    u: Vector  # applied input, (29) with v from (32)
    u_o: Vector  # observer input −G⁻¹ỹ_e (39)
    xp_dot: Vector  # observer flow (20)
    p_hat: Vector  # momentum estimate (19)
    p_d: Vector  # target momentum T⁻¹q̇_d (27)
    q_d: Vector  # reference q_d(t) (7)
    q_e: Vector  # q − q_d (25)
    p_e: Vector  # p̂ − p_d (28)
    y_e: Vector  # passive output ỹ_e (33)
    H_e: float | np.ndarray  # H̃_e (33); shape (N,) for a batch
    geometry: MomentumGeometry
    # from the plain form (None from the compiled twin): ∇_{p_e}H̃_e = p_e + αK_p(q_e + αp_e)
    # (33) and the velocity estimate q̇̂ = Tp̂ (11)
    grad_p: Vector | None = None
    qdot_hat: Vector | None = None


#: One matrix times a vector or a matrix: ``ndarray.dot`` unbound (``np.dot`` goes through a
#: Python-level ``__array_function__`` dispatcher first: 0.77 against 0.54 µs for 7 × 7).
_DOT = np.ndarray.dot
#: The compiled law's empty reference parameters and rows (the other input form is given).
_NO_REFERENCE, _NO_ROWS = np.empty((0, 0)), np.empty((0, 0))


def reference_terms(
    g: MomentumGeometry, q: np.ndarray, reference: Sequence[np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The part of :func:`tracking_law` free of the observer state, at q and the reference
    (q_d, q̇_d, q̈_d): p_d = T⁻¹q̇_d (27), q_e = q − q_d (25), A(q, q̇_d)ᵀ (15) and T⁻¹q̈_d,
    shapes (n,), (n,), (n, n), (n,) (a leading axis N on each for a batch). Two evaluations
    of the law at one instant and configuration share it (the sampled step's)."""
    qd, qd_dot, qd_ddot = reference
    mv = _DOT if q.ndim == 1 else matvec
    T_inv = g.T_inv
    return mv(T_inv, qd_dot), q - qd, g.A_T(qd_dot), mv(T_inv, qd_ddot)


def tracking_law(
    g: MomentumGeometry,
    q: np.ndarray,
    x_p: np.ndarray,
    phi: float | np.ndarray,
    reference: Sequence[np.ndarray],
    gains: TrackingGains,
    *,
    undamped: bool = False,
    unit_input: bool = False,
    shared: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
    energy: bool = True,
) -> ControlOutput:
    """The law (29), (32), (33), (39) and the observer flow (20) at (q, x_p, φ), plain numpy.

    Args:
        g: the momentum geometry at q (one configuration, or a batch of N).
        q, x_p: shape (n,), or (N, n).
        phi: the observer gain φ, a float or shape (N,).
        reference: (q_d, q̇_d, q̈_d) at the instant, each shaped like q.
        gains: α, K_p, K_d (κ is not used here).
        undamped: D0 = 0 (skips the products with D); unit_input: G0 = I (G⁻¹ = T⁻¹).
        shared: :func:`reference_terms` at (g, q, reference) if the caller has them.
        energy: form H̃_e (33); without it ``H_e`` is NaN (the sampled step has no use for it).

    The formulas are rearranged so that the shared products are formed once: with
    ∇_{p_e}H̃_e = p_e + αz (z = K_p(q_e + αp_e), ∇_{q_e}V_d of (36)) the terms T∇V cancel in
    ẋ_p, and α z − p_d = ∇_{p_e}H̃_e − p̂, so that

        ẋ_p = c − φTp̂,   G(u + u_o) = c − (S − D)p̂ + T∇V,
        ỹ_e = T(A(q̇_d)ᵀ∇_{p_e}H̃_e − z − φ∇_{p_e}H̃_e)

    with c = (S − D)∇_{p_e}H̃_e − Tz − K_d∇_{p_e}H̃_e + A(q̇_d)Tp̂ + T⁻¹q̈_d and S = S(q, p̂)
    (tests/test_law.py checks them against (29), (32), (33), (39), (20) written out).
    """
    qd = reference[0]
    a, K_p, K_d = gains.alpha, gains.K_p, gains.K_d
    mv: Callable[[np.ndarray, np.ndarray], np.ndarray]
    mm: Callable[[np.ndarray, np.ndarray], np.ndarray]
    if q.ndim == 1:  # one configuration: plain products (ndarray.dot: half of @'s overhead)
        mv, mm, phi_q = _DOT, _DOT, phi
    else:  # a batch: N matrices (or one for all) times N vectors, φ per sample
        mv, mm, phi_q = matvec, np.matmul, np.asarray(phi)[..., None]
    T, T_inv = g.T, g.T_inv
    # p_d (27), q_e (25), (∂p_d/∂q)ᵀ = A(q, q̇_d)ᵀ (27), (15) and T⁻¹q̈_d
    p_d, q_e, Ad_T, Tinv_qd_ddot = reference_terms(g, q, reference) if shared is None else shared
    p_hat = x_p + phi_q * q  # (19)
    p_e = p_hat - p_d
    s = q_e + a * p_e
    z = mv(K_p, s)  # ∇_{q_e} V_d (36)
    grad_p = p_e + a * z  # ∇_{p_e} H̃_e
    w = mv(T, p_hat)  # q̇̂
    Ap_T = g.A_T(p_hat)
    K = Ap_T - Ap_T.swapaxes(-1, -2)  # S(q, p̂) = T K T (16) ...
    if not undamped:
        K = K - g.terms.D0  # ... and S − D = T (K − D0) T, D = T D0 T (12)
    SD = mm(mm(T, K), T)
    SD_g = mv(SD, grad_p)
    # the part shared by ẋ_p (20) and G(u + u_o) (29) with the KPES v of (32)
    common = SD_g - mv(T, z) - mv(K_d, grad_p) + mv(Ad_T.swapaxes(-1, -2), w) + Tinv_qd_ddot
    xp_dot = common - phi_q * w
    force = common - mv(SD, p_hat) + g.T_grad_V  # G(u + u_o)
    y_e = mv(T, mv(Ad_T, grad_p) - z - phi_q * grad_p)  # (33)
    G_inv = T_inv if unit_input else g.G_inv()  # G⁻¹ = G0⁻¹T⁻¹ (12)
    u_o, u = -mv(G_inv, y_e), mv(G_inv, force + y_e)  # (39), (29)
    H_e = 0.5 * (dot(p_e, p_e) + dot(s, z)) if energy else math.nan  # (33)
    return ControlOutput(u, u_o, xp_dot, p_hat, p_d, qd, q_e, p_e, y_e, H_e, g, grad_p, w)


class TrackingLaw:
    """The law of one controller: its reference, gains and the model's constant D0, G0.

    The object the sampled step reaches the law through
    (:class:`~isstrack_pin.control.sampled_step.StepLaw`).

    Attributes:
        trajectory: the reference q_d(t).
        gains: the controller's :class:`TrackingGains` (shared with its observer).
        undamped: the model's D0 is constant and zero (the law skips the products with D).
        unit_input: the model's G0 is constant and the identity (G⁻¹ = T⁻¹).
        damping_scale: d when the model's D0 is constant and d·I (0 when undamped), else
            ``None``: D = T D0 T = d M⁻¹ (12) then shares M's eigenbasis (the sampled step's
            exponential scheme uses it).
    """

    def __init__(self, model: RobotModel, trajectory: Trajectory, gains: TrackingGains) -> None:
        self.trajectory = trajectory
        self.gains = gains
        constant = model.constant_input_and_damping()
        # constant D0 = 0 and G0 = I (most URDF robots) skip their products in the law
        self.undamped = constant is not None and not np.any(constant[1])
        self.unit_input = constant is not None and np.array_equal(constant[0], np.eye(model.nv))
        self.damping_scale: float | None = None
        if constant is not None:
            d = float(constant[1][0, 0])
            if np.array_equal(constant[1], d * np.eye(model.nv)):
                self.damping_scale = d
        # D0 and G0⁻¹ when constant, stacked with the gains for the compiled law (constants)
        self._DG = None if constant is None else (constant[1], np.linalg.inv(constant[0]))
        self._stacked: tuple[TrackingGains, np.ndarray] | None = None
        self._last: tuple | None = None  # (t, g, q, reference, reference_terms), step_output
        self._ref_of: Trajectory | None = None  # the trajectory ``_ref`` holds the parameters of
        self._ref = _NO_REFERENCE  # (kernel_reference: a sinusoid's, evaluated in the kernel)

    def plain(
        self,
        g: MomentumGeometry,
        q: np.ndarray,
        x_p: np.ndarray,
        phi: float | np.ndarray,
        reference: Sequence[np.ndarray],
    ) -> ControlOutput:
        """:func:`tracking_law` with this law's gains and model flags (one sample or a batch)."""
        return tracking_law(
            g, q, x_p, phi, reference, self.gains,
            undamped=self.undamped, unit_input=self.unit_input,
        )  # fmt: skip

    def output(
        self, t: float, q: Vector, x_p: Vector, phi: float, g: MomentumGeometry
    ) -> ControlOutput:
        """The law at (t, q, x_p, φ) with the geometry g at q: the compiled twin when
        :func:`~isstrack_pin.kernels.compiled`, else the plain form."""
        if _kernels.compiled():
            return self._compiled_output(t, q, x_p, phi, g)
        return self.plain(g, q, x_p, phi, self.trajectory.evaluate(t))

    def step_output(
        self, t: float, q: Vector, x_p: Vector, phi: float, g: MomentumGeometry,
        same_instant: bool = False,
    ) -> ControlOutput:  # fmt: skip
        """:meth:`output` for the sampled step, which evaluates the law two or three times a
        sample: the plain form leaves H̃_e out (``H_e`` NaN) and, with ``same_instant``
        (the previous call of this method had the same t, q and g objects, at another
        observer state), reuses that call's reference and :func:`reference_terms` (checked:
        else they are computed anew)."""
        if _kernels.compiled():
            return self._compiled_output(t, q, x_p, phi, g)
        last = self._last
        if same_instant and last is not None and last[0] == t and last[1] is g and last[2] is q:
            reference, shared = last[3], last[4]
        else:
            reference = self.trajectory.evaluate(t)
            shared = reference_terms(g, q, reference)
            self._last = (t, g, q, reference, shared)
        return tracking_law(
            g, q, x_p, phi, reference, self.gains, undamped=self.undamped,
            unit_input=self.unit_input, shared=shared, energy=False,
        )  # fmt: skip

    def _compiled_output(
        self, t: float, q: Vector, x_p: Vector, phi: float, g: MomentumGeometry
    ) -> ControlOutput:
        """:meth:`output` by the compiled twin."""
        Qd = self.trajectory.evaluate_stacked(t)  # rows q_d, q̇_d, q̈_d
        tm = g.terms
        r = _kernels.law_kernel(
            g.X, g.factors, self.constants(tm), q, x_p, Qd, _NO_REFERENCE, t, tm.grad_V, phi,
            self.gains.alpha, self.undamped, self.unit_input,
        )  # fmt: skip
        return ControlOutput(
            r[0], r[1], r[2], r[3], r[4], Qd[0], r[5], r[6], r[7], float(r[8, 0]), g
        )

    def evaluate(
        self, t: float, q: Vector, x_p: Vector, phi: float, g: MomentumGeometry
    ) -> tuple[Vector, Vector]:
        """(u, ẋ_p) of :meth:`output` (what a simulator integrates)."""
        if _kernels.compiled():  # the kernel call of :meth:`kernel`, inline (the solver's hot path)
            tm = g.terms
            Qd, ref = self.kernel_reference(t)
            r = _kernels.law_kernel(
                g.X, g.factors, self.constants(tm), q, x_p, Qd, ref, t, tm.grad_V, phi,
                self.gains.alpha, self.undamped, self.unit_input,
            )  # fmt: skip
            return r[0], r[2]
        out = self.plain(g, q, x_p, phi, self.trajectory.evaluate(t))
        return out.u, out.xp_dot

    def kernel_reference(self, *times: float) -> tuple[np.ndarray, np.ndarray]:
        """The compiled kernels' reference arguments at ``times``: (empty, a sinusoid's
        parameters (4, n)) for a reference the kernel evaluates itself
        (:func:`~isstrack_pin.trajectories.sinusoid.kernel_reference`), else (the rows
        [q_d, q̇_d, q̈_d] at each time (3k, n), empty)."""
        traj = self.trajectory
        if traj is not self._ref_of:
            self._ref_of, self._ref = traj, kernel_reference(traj)
        ref = self._ref
        return (_NO_ROWS, ref) if ref.shape[0] else (traj.evaluate_stacked(*times), ref)

    def kernel(
        self, Qd: np.ndarray, q: Vector, x_p: Vector, phi: float, g: MomentumGeometry
    ) -> np.ndarray:
        """The compiled twin's rows (u, u_o, ẋ_p, p̂, p_d, q_e, p_e, ỹ_e, [H̃_e, 0, …]), shape
        (9, n), with the reference ``Qd`` = [q_d, q̇_d, q̈_d] stacked (3, n)."""
        tm = g.terms
        return _kernels.law_kernel(
            g.X, g.factors, self.constants(tm), q, x_p, Qd, _NO_REFERENCE, 0.0, tm.grad_V, phi,
            self.gains.alpha, self.undamped, self.unit_input,
        )  # fmt: skip

    def constants(self, terms: ModelTerms | None) -> np.ndarray:
        """[D0, G0⁻¹, K_p, K_d], shape (4, n, n), the compiled law's constant input: kept
        while the model's D0, G0 are constant (then ``terms`` may be ``None``) and the gains
        object is the same."""
        gains = self.gains
        if self._DG is None:
            terms = cast(ModelTerms, terms)  # a model with varying D0, G0 passes its terms
            return np.stack([terms.D0, cast(Matrix, terms.G0_inv), gains.K_p, gains.K_d])
        if self._stacked is None or self._stacked[0] is not gains:
            self._stacked = (gains, np.stack([*self._DG, gains.K_p, gains.K_d]))
        return self._stacked[1]
