"""The closed loop's flow ẏ = [q̇, q̈, ẋ_p] in one compiled call, on the continuous-time
simulator's hot path.

The general right-hand side (:class:`~isstrack_pin.simulation.continuous._ClosedLoop`) asks the
controller for (u, ẋ_p) (the geometry at q, then the law: two kernel calls and their Python)
and the plant model for q̈ (Pinocchio's ABA), about 50 µs on the 2-link arm, most of it Python
around a few microseconds of arithmetic. :class:`OneCallFlow` does the same in one call of
:func:`isstrack_pin.kernels.continuous.closed_loop_to`, which forms the terms and the geometry
at q, the law, and q̈ = M⁻¹(τ − C(q, q̇)q̇ − ∇V) from the same M and ∂M/∂q, and hands the
geometry to the controller's cache (the flow margin and the jumps at that q reuse it). The
kernel writes into two sets of arrays in turn, and the controller keeps each as a
:class:`~isstrack_pin.geometry.tree_geometry.PendingGeometry`, copied into a geometry of its
own only when asked for (the event function asks once a step; the solver's other trial states
never are), and forgotten before its arrays are written again.

It applies when the plant is the controller's model (an
:class:`~isstrack_pin.control.iss_controller.ISSTrackingController` whose evaluation is the
library's), that model has the one-call geometry
(:func:`~isstrack_pin.geometry.tree_geometry.tree_geometry`: a kinematic tree of at most 16
joints, constant G0 and D0), there is no measurement noise and no velocity oracle, and, checked
once when the simulation is set up, its ẏ at the initial state equals the general right-hand
side's to 1e-10 (so the plant's q̈ is still ABA's, to rounding). Anything unusual at a state
(M not positive definite, a non-finite ẏ) goes to the general right-hand side, which raises the
error that names it; so does a state at a q whose geometry the controller already has (a
solver's first step after a jump), which the general side then reuses.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import kernels as _kernels
from .._validation import Vector
from ..control.iss_controller import ISSTrackingController
from ..control.law import TrackingLaw
from ..geometry.tree_geometry import PendingGeometry, TreeGeometry, tree_geometry
from .setup import RunSetup

__all__ = ["AGREEMENT", "OneCallFlow", "one_call_flow"]

#: The relative agreement with the general right-hand side required at set-up.
AGREEMENT = 1e-10


class OneCallFlow:
    """ẏ at (t, y) in one kernel call, or ``None`` where the general right-hand side must
    answer (module docstring)."""

    def __init__(self, setup: RunSetup, one: TreeGeometry) -> None:
        ctrl = setup.controller
        assert isinstance(ctrl, ISSTrackingController)
        self.ctrl, self.law, self.one = ctrl, ctrl.law, one
        self.n = setup.n
        self.disturbance = setup.disturbance
        self.no_delta = np.zeros(setup.n)
        self.G0 = np.ascontiguousarray(one.G0, dtype=np.float64)
        # two sets of arrays for the kernel, written in turn; the controller keeps each as a
        # PendingGeometry until the next-but-one call (it keeps two geometries)
        self.slots = [(np.empty(setup.n), one.arrays()) for _ in range(2)]
        self.pending: list[PendingGeometry | None] = [None, None]
        self.next = 0

    def __call__(self, t: float, y: Vector) -> Vector | None:
        key = y[: self.n].tobytes()
        if self.ctrl.has_geometry(key):  # (a restart at a known q: the general side reuses it)
            return None
        return self.evaluate(t, y, key)

    def evaluate(self, t: float, y: Vector, key: bytes) -> Vector | None:
        """ẏ by the kernel, whether or not the controller knows the geometry at q (``key``:
        ``q.tobytes()``), which it then keeps; ``None`` where the kernel cannot answer."""
        n, ctrl, law = self.n, self.ctrl, self.law
        k = self.next
        self.next = 1 - k
        stale = self.pending[k]
        if stale is not None:  # its arrays are written below
            ctrl.drop_geometry(stale)
            self.pending[k] = None
        q, out = self.slots[k]
        q[:] = y[:n]
        delta = self.no_delta
        if self.disturbance is not None:  # (the kernel's one layout, whatever the callable gives)
            delta = np.ascontiguousarray(self.disturbance(t), dtype=np.float64)
        Qd, ref = law.kernel_reference(t)
        y_dot = np.empty(y.shape[0])  # (fresh: the solver keeps it)
        try:
            finite = _kernels.closed_loop_kernel(
                q, y[n : 2 * n], y[2 * n :], delta, *self.one.args, law.constants(None), Qd, ref,
                t, ctrl.observer.phi, law.gains.alpha, law.undamped, law.unit_input, self.G0,
                self.one.singular_ratio, *out, y_dot,
            )  # fmt: skip
        except (np.linalg.LinAlgError, ZeroDivisionError):
            return None
        if not finite:
            return None
        kept = self.pending[k] = PendingGeometry(self.one, q, out)
        ctrl.keep_geometry(key, kept)
        return y_dot


def one_call_flow(
    setup: RunSetup, general: Callable[[float, Vector], Vector], y0: Vector
) -> OneCallFlow | None:
    """The :class:`OneCallFlow` of a run, or ``None`` where it does not apply (module
    docstring); ``general`` is the general right-hand side it is checked against at
    (t0, ``y0``)."""
    ctrl = setup.controller
    if not (
        isinstance(ctrl, ISSTrackingController)
        and _kernels.compiled()
        and getattr(ctrl.evaluate, "__func__", None) is ISSTrackingController.evaluate
        and getattr(ctrl.law.evaluate, "__func__", None) is TrackingLaw.evaluate
        and setup.plant_model is ctrl.model
        and setup.noise is None
        and not setup.oracle
    ):
        return None
    one = tree_geometry(ctrl.model)
    if one is None or ctrl.n_states != setup.n:
        return None
    flow = OneCallFlow(setup, one)
    fast = flow.evaluate(setup.t0, y0, y0[: setup.n].tobytes())  # (q0's geometry is known)
    plain = general(setup.t0, y0)  # (with the geometry the kernel formed: the law is the
    # kernel's either way; what this compares is the plant's q̈ with ABA's)
    scale = max(float(np.max(np.abs(plain))), 1.0)
    if fast is None or not float(np.max(np.abs(fast - plain))) <= AGREEMENT * scale:
        return None
    return flow
