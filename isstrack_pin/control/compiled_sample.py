"""The sampled step in one compiled call per sample, where the robot allows it.

:class:`CompiledSample` runs a whole sample of the exponential scheme
(:meth:`~isstrack_pin.control.sampled_step.SampledDataStep.__call__`) as one call of
:func:`~isstrack_pin.kernels.sampled_step.sample_kernel`: the model's terms from the kinematic
tree (no Pinocchio call, no :class:`~isstrack_pin.geometry.momentum.MomentumGeometry`
object), the observer update, the jumps, the held torque and the loop monitor's gap, and a
:class:`~isstrack_pin.trajectories.sinusoid.SinusoidTrajectory` reference (by its compiled
twin, called inside: a second kernel call from Python cost about 5 µs a sample). The Python
around it validates (t, q), evaluates any other reference and keeps the loop memory and the
record exactly as the general path does, so the two can follow each other in one run.

It is used when the step would otherwise take the general compiled path with nothing the
kernel does not do: the kernels are compiled, the scheme is ``"exponential"``, the
prediction is ``"expand"`` or ``"sample"``, there is no measurement delay, and the model is
a :class:`~isstrack_pin.models.pinocchio_model.PinocchioModel` with a kinematic tree, or one
in other coordinates θ with r = Pθ (a :class:`~isstrack_pin.models.reparametrize.
ReparametrizedModel`, e.g. the paper's absolute angles on a URDF arm), whose M and ∇V the
kernel reproduces to 1e-10 at two configurations when the step is set up (CRBA and gravity,
through the congruence; the kernel's own terms, by :meth:`CompiledSample.terms`), with
constant D0 and G0. Anything unusual at a sample (M not positive definite, φ needing too
many jumps, a non-finite torque, a q that is not a finite float64 vector) is handed back to
the general path, which raises the error that names it.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from .. import kernels as _kernels
from .._validation import Vector
from ..models.tree_agreement import tree_terms_agree
from .sample_record import LoopMemory, SampledStep

__all__ = ["CompiledSample", "compiled_sample"]

#: The strides of a contiguous float64 vector: the only layout the kernel is compiled for.
_STRIDE = (8,)


class CompiledSample:
    """What :func:`~isstrack_pin.kernels.sampled_step.sample_kernel` needs that stays fixed over a
    run (the tree's arrays, the armature, the flags), and the call of one sample."""

    def __init__(self, step: Any, tree_args: tuple) -> None:
        """``step``: the :class:`~.sampled_step.SampledDataStep` that owns this object;
        ``tree_args``: its model's :meth:`~isstrack_pin.models.base.RobotModel._tree_arguments`
        (the tree's arrays, the armature, P)."""
        from ..control.observer import _MAX_JUMPS_AT_ONCE
        from ..geometry.momentum import _SINGULAR_RATIO
        from ..kernels.sampled_step import memory_set, memory_size

        model = step.model
        self.model_args = (*tree_args, _SINGULAR_RATIO)
        # writable C-ordered arrays (copies where needed): numba compiles one signature per
        # layout and flag, so a read-only G0 of one model and a writable one of another
        # would compile the kernel twice
        own: Any = ("C", "W")  # (numpy's stubs type the flags as literals)
        self.step = step
        self.G0 = np.require(model.constant_input_and_damping()[0], np.float64, own)
        self.mode = 0 if step.prediction == "expand" else 1
        self.max_jumps = _MAX_JUMPS_AT_ONCE
        self.n = model.nv
        n = self.n
        # the loop memory's two sets in one arena (ẋ_p^free, ỹ_e, the fast term, u, q, q̇̂, G,
        # X, Uᵀ and the eigensolvers' bases W and vectors w), written in turn: a sample reads
        # the last one's; one array argument of the kernel where nineteen were
        self.memory = np.zeros((2, memory_size(n)))
        # (the kernel's own function run by numpy: its views, without loading it from numba's
        # cache, ~6 ms of a fresh process's first torque)
        self._views = [memory_set.py_func(self.memory, k, n) for k in (0, 1)]
        self._bases = [(v[10], v[8]) for v in self._views]  # (X, Uᵀ) as the memory keeps them
        self._last: int | None = None  # the set the last sample the kernel did wrote
        self._run = 0  # the kernel's samples in a row, up to the last sample
        self._law_key: tuple = ()  # what the law's constant arguments were built from
        self._law_args: tuple = ()

    def __call__(self, mem: LoopMemory, t: float, q: Any) -> Vector | None:
        """The torque to hold from sample (t, q), or ``None`` when the general path must run
        this sample (nothing is changed then)."""
        n = self.n
        if not (type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (n,)):
            return None
        if q.strides != _STRIDE or not q.flags.writeable:  # (the kernel's one layout)
            q = q.copy()
        if not math.isfinite(t := float(t)):  # (a non-finite q: M, p̂ or u are, and the
            return None  # kernel hands the sample back)
        h = t - mem.t
        if h < 0.0:
            return None
        hp = h if h > 0.0 else mem.h  # the period the coming torque is held for
        h_m = 0.0 if mem.t_meas is None else t - mem.t_meas
        turn = 1 if self._last == 0 else 0
        res = np.empty((5, n))  # x_p⁺, p̂, u, u, q̇̂: new arrays (the record keeps them)
        try:
            r = self._kernel(mem, t, q, hp, h_m, turn, res)
        except np.linalg.LinAlgError:  # a non-finite state: the general path names it
            return None
        if r[0] != 0:
            return None
        u = self._keep(mem, t, h, hp, r, turn, res)
        self._last = turn
        self._run += 1
        return u

    def _law_constants(self) -> tuple:
        """The law's arguments that change only with the gains or κ (C, G0, α, κ, flags)."""
        law, obs = self.step.law, self.step.observer
        key = self._law_key
        if not key or key[0] is not law.gains or key[1] != obs.kappa:
            self._law_key = (law.gains, obs.kappa)
            self._law_args = (
                law.constants(None), self.G0, law.gains.alpha, obs.kappa, law.undamped,
                law.unit_input, self.max_jumps,
            )  # fmt: skip
        return self._law_args

    def terms(self, q: Vector) -> tuple[np.ndarray, Vector]:
        """(M, ∇V) at q as the kernel forms them, by the kernel itself in mode
        :data:`~isstrack_pin.kernels.sampled_step.TERMS_ONLY` with the arguments of a first
        sample (one compiled signature: no other kernel to load or compile for the check)."""
        from ..kernels.sampled_step import TERMS_ONLY, memory_set

        n, memory, last = self.n, self.memory, self._last
        self.memory = scratch = np.zeros_like(memory)  # (the run's memory is left as it is)
        res = np.empty((5, n))
        self._last = None
        try:
            self._kernel(LoopMemory(0.0), 0.0, np.require(q, np.float64, ("C", "W")), 0.0, 0.0,
                         0, res, TERMS_ONLY)  # fmt: skip
        finally:
            self.memory, self._last = memory, last
        return memory_set.py_func(scratch, 0, n)[7].copy(), res[0]

    def _kernel(
        self, mem: LoopMemory, t: float, q: Vector, hp: float, h_m: float, k_out: int,
        res: np.ndarray, mode: int | None = None,
    ) -> tuple:  # fmt: skip
        """The kernel's call: its inputs from the loop memory (what the general path's
        ``_begin`` and ``_compiled_exponential`` pass), written into the arena's set ``k_out``;
        ``mode`` the kernel's (default: the step's prediction)."""
        mode = self.mode if mode is None else mode
        step, law, obs = self.step, self.step.law, self.step.observer
        update = (
            h_m > 0.0 and mem.xp_free is not None and mem.applied.maxlen == 1
            and len(mem.applied) == 1
        )  # fmt: skip
        tau = 0.5 * hp
        k_in = 1 - k_out
        rec = step.last
        has_prev = rec is not None and mem.q_prev is not None
        basis = mem.basis  # either path's
        extrapolate = 0.0
        if mode == 0 and h_m > 0.0 and tau > 0.0 and basis is not None:
            extrapolate = tau / h_m  # ∂T⁻¹/∂q extrapolated from the last sample
        if self._last != k_in or mem.xp_free is not self._views[k_in][0]:
            self._load(mem, k_in, update, extrapolate > 0.0, has_prev)
            self._run = 0  # (the last sample was the general path's, or none was)
        # the eigensolvers' starts: none, the last sample's bases, or also the one before
        warm = 0 if self._last is None else (2 if self._run >= 2 else 1)
        Qd, ref = law.kernel_reference(t, t + tau)  # (a sinusoid: evaluated in the kernel)
        return _kernels.sample_kernel(
            q, *self.model_args, *self._law_constants(), obs.x_p, obs.phi, t, Qd, ref, tau,
            hp, h_m, update, update and mem.clipped[0], extrapolate, mode, self.memory, k_in,
            k_out, warm, has_prev, res,
        )  # fmt: skip

    def _load(
        self, mem: LoopMemory, k: int, update: bool, extrapolate: bool, has_prev: bool
    ) -> None:
        """Copy what the kernel will read of the loop memory into the arena's set ``k``: the
        last sample was the general path's, or this object's first (its eigenvectors, the
        warm start, stay those of this object's last sample)."""
        xp_free, y_e, fast, u, q, qdot, _, G, Ut, _, X = self._views[k]
        if update:
            xp_free[:], y_e[:], G[:] = mem.xp_free, mem.y_e, mem.G
            u[:], fast[:] = mem.applied[0], mem.fast[0]
        if extrapolate and mem.basis is not None:
            X[:], Ut[:] = mem.basis[0], mem.basis[1]
        if has_prev:
            q[:], qdot[:] = mem.q_prev, self.step.last.qdot_hat

    def _keep(
        self, mem: LoopMemory, t: float, h: float, hp: float, r: tuple, k: int, res: np.ndarray
    ) -> Vector:
        """Keep the sample the kernel did in the observer, the loop memory and the record
        (:meth:`~.sampled_step.SampledDataStep.record`'s fields), and return the torque."""
        step, obs, last = self.step, self.step.observer, self.step.last
        _, phi, jumps, margin, lam_D, lam_min, gap = r
        x_new, p_hat, u, u_out, qdot_hat = res[0], res[1], res[2], res[3], res[4]
        if h > 0.0:
            mem.h = h
        if mem.times.maxlen != 1:  # no delay: the last sample's torque only
            mem.times, mem.applied, mem.clipped, mem.fast = (deque(maxlen=1) for _ in range(4))
        mem.times.append(t)
        obs.set_state(x_p=x_new, phi=phi)
        xp_free, y_e, fast, u_held, q, _, _, G, _, _, _ = self._views[k]
        step._fast_pending = fast
        lam_T = 1.0 / math.sqrt(lam_min)  # λ_max(T) (9)
        saturated = False
        if step.torque_limits is not None:
            u, saturated = step.saturate(mem, u)
            if saturated:
                u_out = u.copy()
                u_held[:] = u  # what the next sample's flow holds
        zeta, gap = step.watch(mem, t, q, hp, lam_T, lam_D, gap if last is not None else None)
        mem.xp_free, mem.G, mem.y_e = xp_free, G, y_e
        mem.applied.append(u)
        mem.clipped.append(saturated)
        mem.fast.append(fast)
        mem.t, mem.t_meas, mem.geometry, mem.basis = t, t, None, self._bases[k]
        step.last = SampledStep._make((  # (_make costs less than the named tuple's __new__)
            t, p_hat, qdot_hat, phi, jumps, margin, hp * (phi * lam_T + lam_D), u, saturated,
            mem.saturated_samples, zeta, gap,
        ))  # fmt: skip
        return u_out


def compiled_sample(step: Any) -> CompiledSample | None:
    """A :class:`CompiledSample` for ``step`` if its model, scheme and options allow one
    (module docstring), else ``None``."""
    model = step.model
    if not (
        _kernels.compiled()
        and step.scheme == "exponential"
        and step.prediction in ("expand", "sample")
        and step.delay == 0
        and getattr(step.law, "_DG", None) is not None
    ):
        return None
    tree_args = model._tree_arguments()
    if tree_args is None:
        return None
    one = CompiledSample(step, tree_args)
    return one if tree_terms_agree(model, one.terms) else None
