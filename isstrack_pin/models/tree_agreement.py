"""Whether a kinematic tree's kernel describes a model: its M and ∇V against the model's own.

The one-call paths (the sampled step's, :mod:`isstrack_pin.control.compiled_sample`, and the
geometry's, :mod:`isstrack_pin.geometry.tree_geometry`) form the terms from the model's
kinematic tree in compiled code instead of asking the model (Pinocchio's CRBA and gravity).
:func:`tree_terms_agree` is the check they make first: a tree that does not describe the model
(an inertia or an armature the kernel reads otherwise) is refused, never used.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .._validation import Vector
from .base import RobotModel

__all__ = ["AGREEMENT", "tree_terms_agree"]

#: M and ∇V of a tree's kernel against the model's own (CRBA, gravity), relative to their size.
AGREEMENT = 1e-10
#: A joint range wider than this (rad or m) counts as unbounded for the check's second
#: configuration, which is 30 % into each bounded range and 0.4 off the middle otherwise.
_SPAN = 100.0


def tree_terms_agree(model: RobotModel, terms_of: Callable[[Vector], tuple]) -> bool:
    """Whether ``terms_of(q)`` = (M, ∇V), a kernel's terms, equal ``model``'s own
    (:meth:`~.base.RobotModel.mass_matrix`, :meth:`~.base.RobotModel.potential_gradient`: CRBA
    and gravity on a Pinocchio model) to :data:`AGREEMENT` at two configurations, the neutral
    one and one off the middle of each joint's range."""
    lo, hi = model.position_limits
    q_mid = model.neutral()
    with np.errstate(over="ignore", invalid="ignore"):  # (Pinocchio's default limits: ±1.8e308)
        span = hi - lo
    bounded = np.isfinite(span) & (span <= _SPAN)
    q_off = np.where(bounded, np.where(bounded, lo, 0.0) + 0.3 * np.where(bounded, span, 0.0),
                     q_mid + 0.4)  # fmt: skip
    for q in (q_mid, q_off):
        M_own, grad_V_own = model.mass_matrix(q), model.potential_gradient(q)
        M, grad_V = terms_of(q)
        scale_M = float(np.abs(M_own).max())
        scale_V = float(np.abs(grad_V_own).max()) + scale_M
        if not (  # (a NaN refuses too)
            float(np.abs(M - M_own).max()) <= AGREEMENT * scale_M
            and float(np.abs(grad_V - grad_V_own).max()) <= AGREEMENT * scale_V
        ):
            return False
    return True
