"""The momentum geometry at a validated q on the hot paths: in one compiled call for a model
that is a small kinematic tree.

:func:`geometry_at` is what the simulator's and the controller's evaluations call. The general
route, :func:`~isstrack_pin.geometry.momentum.geometry_from_terms` of the model's terms, takes
Pinocchio's CRBA and gravity, the tree's kernel for ∂M/∂q and ∂∇V/∂q, and a second kernel for
the geometry: three calls into C and eleven arrays returned from numba (about 0.65 µs each),
which cost more than the arithmetic on a small robot.

:class:`TreeGeometry` does it in one call of :func:`isstrack_pin.kernels.momentum.
tree_geometry_to`, which writes the terms and the geometry into arrays allocated here. It
applies to a model whose :meth:`~isstrack_pin.models.base.RobotModel._tree_arguments` are
given (a Pinocchio model with a kinematic tree, or one in coordinates θ with r = Pθ; constant
G0 and D0) with at most :data:`~isstrack_pin.models.kinematic_tree.STATE_ABOVE` joints. The
tree's own M (with the joints' armature) stands in for CRBA's, after
:func:`~isstrack_pin.models.tree_agreement.tree_terms_agree` has found the two equal to 1e-10
when the object is made. Above that size the general route is as fast (its geometry rotates
∂M/∂q from the tree's state) and is kept.
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernels as _kernels
from .._validation import Vector
from ..models.base import ModelTerms, RobotModel
from ..models.kinematic_tree import STATE_ABOVE
from ..models.tree_agreement import tree_terms_agree
from .momentum import _SINGULAR_RATIO, MomentumGeometry, geometry_from_terms

__all__ = ["PendingGeometry", "TreeGeometry", "geometry_at", "tree_geometry"]

#: The strides of a contiguous float64 vector: the layout the kernel is compiled for.
_STRIDE = (8,)
#: ``tree_geometry``'s answer for a model, kept on the model (formed once; asked every call).
_KEY = "_one_call_geometry"


class TreeGeometry:
    """The geometry of one model at any q by one kernel call (module docstring)."""

    #: M counts as singular where λ_min ≤ this × λ_max (the general path's test).
    singular_ratio = _SINGULAR_RATIO

    def __init__(self, model: RobotModel, tree_args: tuple) -> None:
        """``tree_args``: ``model._tree_arguments()``."""
        constant = model.constant_input_and_damping()
        assert constant is not None  # (a model with tree arguments has them constant)
        self.G0, self.D0 = constant
        self.G0_inv = np.linalg.inv(self.G0)
        self.n = model.nv
        self.args = tree_args

    def __call__(self, q: Vector) -> MomentumGeometry | None:
        """The geometry at a validated q (finite float64, shape (n,)), or ``None`` when M is
        not finite or not positive definite (the general path then raises the error that
        says so)."""
        if q.strides != _STRIDE or not q.flags.writeable:  # (the kernel's one layout)
            q = q.copy()
        out = self.arrays()
        try:
            finite = _kernels.tree_geometry_kernel(q, *self.args, *out)
        except (np.linalg.LinAlgError, ZeroDivisionError):
            return None
        return self.geometry(q, out) if finite else None

    def arrays(self) -> tuple[np.ndarray, ...]:
        """Fresh arrays for the kernel to write: M, ∂M/∂q, H = ∂∇V/∂q, ∇V, λ, U, [Uᵀ, T, T⁻¹],
        X and s = √λ, shapes as :func:`isstrack_pin.kernels.momentum.tree_geometry_to` says."""
        n = self.n
        return (
            np.empty((n, n)), np.empty((n, n, n)), np.empty((n, n)), np.empty(n), np.empty(n),
            np.empty((n, n)), np.empty((3, n, n)), np.empty((n, n, n)), np.empty(n),
        )  # fmt: skip

    def geometry(self, q: Vector, arrays: tuple[np.ndarray, ...]) -> MomentumGeometry | None:
        """The geometry at q from the kernel's finite output ``arrays`` (:meth:`arrays`), or
        ``None`` when M is not positive definite."""
        M, dM, H, grad_V, lam, U, F, X, s = arrays
        if not (math.isfinite(lam[-1]) and lam[0] > self.singular_ratio * lam[-1]):
            return None
        terms = ModelTerms(q, M, dM, grad_V, self.G0, self.D0, self.G0_inv, H)
        g = MomentumGeometry(terms, F[1], F[2], None, lam, U, X, F[0])
        g.factors, g.s = F, s
        return g

    def stacked_terms(self, Q: np.ndarray) -> ModelTerms:
        """The terms at each row of ``Q`` (N, n; validated configurations) as one
        :class:`ModelTerms` with a leading axis N (:meth:`ModelTerms.stack`'s form), from one
        kernel call: the recorder's at its output samples."""
        Q = np.ascontiguousarray(Q, dtype=np.float64)
        N, n = Q.shape
        M, H, dM = np.empty((N, n, n)), np.empty((N, n, n)), np.empty((N, n, n, n))
        grad_V = np.empty((N, n))
        _kernels.stacked_tree_terms_kernel(Q, *self.args, M, dM, H, grad_V)
        G0, D0, G0_inv = (np.repeat(A[None], N, axis=0) for A in (self.G0, self.D0, self.G0_inv))
        return ModelTerms(Q, M, dM, grad_V, G0, D0, G0_inv, H)

    def terms(self, q: Vector) -> tuple[np.ndarray, Vector]:
        """(M, ∇V) at q as the kernel forms them (for :func:`tree_terms_agree`)."""
        out = self.arrays()
        _kernels.tree_geometry_kernel(np.require(q, np.float64, ("C", "W")), *self.args, *out)
        return out[0], out[3]


class PendingGeometry:
    """The geometry at q as a kernel left it in arrays its caller writes again later (the
    simulator's one-call flow, :mod:`isstrack_pin.simulation.one_call_flow`): made a
    :class:`MomentumGeometry` of its own copies when first asked for, which is rarely (the
    solver's trial states are never asked again)."""

    __slots__ = ("arrays", "one", "q")

    def __init__(self, one: TreeGeometry, q: Vector, arrays: tuple[np.ndarray, ...]) -> None:
        """``q`` and ``arrays`` (:meth:`TreeGeometry.arrays`): finite, M positive definite."""
        self.one, self.q, self.arrays = one, q, arrays

    def materialize(self) -> MomentumGeometry:
        """The geometry, from copies of the arrays."""
        g = self.one.geometry(self.q.copy(), tuple(a.copy() for a in self.arrays))
        assert g is not None  # (checked by whoever made this object)
        return g


def tree_geometry(model: RobotModel) -> TreeGeometry | None:
    """The :class:`TreeGeometry` of ``model``, or ``None`` when the kernels are off, the
    model gives no tree arguments, has more than ``STATE_ABOVE`` joints or its tree's terms
    disagree with its own; decided once per model (kept on it) while the kernels are on."""
    if not _kernels.compiled():
        return None
    found = model.__dict__.get(_KEY, _KEY)
    if found is not _KEY:
        return found
    one = None
    tree_args = model._tree_arguments() if model.nv <= STATE_ABOVE else None
    if tree_args is not None:
        one = TreeGeometry(model, tree_args)
        if not tree_terms_agree(model, one.terms):
            one = None
    model.__dict__[_KEY] = one
    return one


def geometry_at(model: RobotModel, q: Vector) -> MomentumGeometry:
    """:func:`~isstrack_pin.geometry.momentum.momentum_geometry` for a validated ``q`` (finite
    float64, shape (n,)), with no checks of ``q``: the one call of :func:`tree_geometry` where
    the model has one, else the model's terms and their geometry."""
    one = tree_geometry(model)
    if one is not None:
        g = one(q)
        if g is not None:
            return g
    return geometry_from_terms(model._terms(q))
