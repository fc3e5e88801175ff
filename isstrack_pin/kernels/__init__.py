"""Compiled twins of the plain formulas (optional: ``pip install "isstrack_pin[fast]"``, numba).

Each formula has one plain numpy home and at most one compiled twin here, in a module named
after the plain one (tests/test_twins.py holds the table and checks each pair to 1e-12):

=====================================  ==========================================
plain form                             compiled twin
=====================================  ==========================================
:mod:`isstrack_pin.geometry.momentum`  :mod:`.momentum` (``geometry_kernel``)
:mod:`isstrack_pin.control.observer`   :mod:`.observer` (``flow_margin_kernel``)
:mod:`isstrack_pin.geometry.prediction`  :mod:`.prediction` (``predicted_to``)
:mod:`isstrack_pin.control.law`        :mod:`.law` (``law_kernel``)
:mod:`isstrack_pin.control.sampled_step`  :mod:`.sampled_step` (``step_kernel``, ``exponential_*``,
                                       ``sample_kernel``: a whole sample, from q)
:mod:`isstrack_pin.models.kinematic_tree`  :mod:`.kinematic_tree`
:mod:`isstrack_pin.models.reparametrize`  :mod:`.reparametrize` (``congruence_kernel``)
:mod:`isstrack_pin.trajectories`       :mod:`.trajectories` (``sinusoid_kernel``)
:mod:`isstrack_pin.simulation.continuous`  :mod:`.continuous` (``closed_loop_to``: the flow of
                                       plant + controller, from q and q̇)
=====================================  ==========================================

A kernel does in one call what its plain form does with a few dozen numpy calls, so that
numpy's per-call overhead on the small matrices of a robot disappears; the shared loop
helpers are in :mod:`._linalg`, and the small eigenproblems, warm-started from the last
sample's eigenvectors, in :mod:`._eigen`. **One switch** says which backend runs: :func:`compiled`
(numba installed, not disabled by ``ISSTRACK_NO_NUMBA=1`` or by setting :data:`AVAILABLE` to
``False``, and the kernels loaded). numba is imported on the first kernel call, not with the
library, and its compilation is cached on disk in a directory keyed on the version and the
kernel sources (:mod:`isstrack_pin.kernels.cache`): the first run after installing compiles
(80–110 s for a robot's step on two cores) and says so first, with one
:class:`~isstrack_pin.exceptions.CompilingKernelsWarning`; later runs load the machine code.
"""

from __future__ import annotations

import importlib.util
import os
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = [
    "AVAILABLE",
    "closed_loop_kernel",
    "compiled",
    "congruence_kernel",
    "congruent_terms_kernel",
    "exponential_step_kernel",
    "exponential_torque_kernel",
    "flow_margin_kernel",
    "geometry_kernel",
    "geometry_tree_kernel",
    "law_kernel",
    "mass_derivatives_kernel",
    "mass_derivatives_state_kernel",
    "plain",
    "sample_kernel",
    "sinusoid_kernel",
    "stacked_tree_terms_kernel",
    "state_flow_margin_kernel",
    "step_kernel",
    "torque_kernel",
    "tree_geometry_kernel",
    "tree_terms_kernel",
    "usable",
]

#: Whether the kernels may be used (numba installed and not disabled); the setting behind
#: :func:`compiled` (set it to ``False`` to run the plain numpy forms).
AVAILABLE = importlib.util.find_spec("numba") is not None and not os.environ.get(
    "ISSTRACK_NO_NUMBA"
)


_LOADED = False
#: The :func:`plain` depth of each thread inside one, by thread identifier (empty otherwise).
_plain_depth: dict[int, int] = {}


def usable() -> bool:
    """Whether to use the kernels: numba is installed, not disabled, and the kernels load.

    The first call imports them (numba caches the compiled code in a directory keyed on the
    package version and every kernel source file, under ``NUMBA_CACHE_DIR`` when set:
    :mod:`isstrack_pin.kernels.cache`). If loading fails, a warning says why and the numpy
    path is used from then on."""
    global AVAILABLE
    if AVAILABLE and not _LOADED:
        try:
            _load()
        except Exception as exc:  # a broken numba install must not break the library
            AVAILABLE = False
            from ..exceptions import IsstrackWarning

            warnings.warn(
                f"the compiled kernels (numba) could not be loaded ({exc}); using numpy",
                IsstrackWarning,
                stacklevel=2,
            )
    return AVAILABLE


def compiled() -> bool:
    """The one switch: whether the compiled twins run (else the plain numpy forms).

    True when numba is installed, :data:`AVAILABLE` is set (``ISSTRACK_NO_NUMBA=1`` clears it),
    the kernels load (:func:`usable`) and this thread is not inside :func:`plain`."""
    if _plain_depth and threading.get_ident() in _plain_depth:  # (an empty dict: one test)
        return False
    if _LOADED:
        return AVAILABLE
    return AVAILABLE and usable()


@contextmanager
def plain() -> Iterator[None]:
    """Run the plain numpy forms in this thread for the block, whatever :func:`compiled`
    would say, without loading or importing a kernel.

    For one-off set-up work that a loop's own kernel does not need: loading each of numba's
    cached kernels costs 10–120 ms in a fresh process (``benchmarks/fresh_process.py``), and
    the initial state of the observer or a check at set-up is a single evaluation whose plain
    form takes about a millisecond. Other threads are not affected."""
    thread = threading.get_ident()
    depth = _plain_depth.get(thread, 0)
    _plain_depth[thread] = depth + 1
    try:
        yield
    finally:
        if depth:
            _plain_depth[thread] = depth
        else:
            del _plain_depth[thread]


def _load() -> None:
    """Import the compiled kernels and put them in place of the stubs below."""
    global _LOADED
    from . import (
        continuous,
        kinematic_tree,
        law,
        momentum,
        observer,
        reparametrize,
        sampled_step,
        trajectories,
    )

    globals().update(
        geometry_kernel=momentum.geometry_kernel,
        geometry_tree_kernel=momentum.geometry_tree_kernel,
        flow_margin_kernel=observer.flow_margin_kernel,
        state_flow_margin_kernel=observer.state_flow_margin_kernel,
        law_kernel=law.law_kernel,
        congruence_kernel=reparametrize.congruence_kernel,
        sinusoid_kernel=trajectories.sinusoid_kernel,
        mass_derivatives_kernel=kinematic_tree.mass_derivatives_kernel,
        mass_derivatives_state_kernel=kinematic_tree.mass_derivatives_and_state,
        congruent_terms_kernel=kinematic_tree.congruent_terms_kernel,
        step_kernel=sampled_step.step_kernel,
        torque_kernel=sampled_step.torque_kernel,
        exponential_step_kernel=sampled_step.exponential_step_kernel,
        exponential_torque_kernel=sampled_step.exponential_torque_kernel,
        tree_terms_kernel=kinematic_tree.tree_terms,
        sample_kernel=sampled_step.sample_kernel,
        tree_geometry_kernel=momentum.tree_geometry_to,
        closed_loop_kernel=continuous.closed_loop_to,
        stacked_tree_terms_kernel=kinematic_tree.tree_model_terms_to,
    )
    _LOADED = True


def geometry_kernel(M, dM):  # replaced by the compiled kernel on first use
    """(λ, U, [Uᵀ, T, T⁻¹], X, √λ) with X[i] = Uᵀ(∂T⁻¹/∂qᵢ)U: (8) and (14) in M's eigenbasis."""
    _load()
    return geometry_kernel(M, dM)


def geometry_tree_kernel(X, M, S, Y, F, parents):
    """(λ, U, [Uᵀ, T, T⁻¹], √λ) of M, with X[i] = Uᵀ(∂T⁻¹/∂qᵢ)U written into ``X`` from a
    kinematic tree's state (S, Y, F, parents) at q (:func:`.momentum.geometry_tree_to`)."""
    _load()
    return geometry_tree_kernel(X, M, S, Y, F, parents)


def flow_margin_kernel(X, F, s, p_hat, phi, kappa):
    """λ_min(φT − symm S̄(q, p̂)) − κ (20) (:mod:`.observer`)."""
    _load()
    return flow_margin_kernel(X, F, s, p_hat, phi, kappa)


def state_flow_margin_kernel(X, F, s, x_p, q, phi, kappa):
    """The flow margin (20) at p̂ = x_p + φq (:mod:`.observer`)."""
    _load()
    return state_flow_margin_kernel(X, F, s, x_p, q, phi, kappa)


def law_kernel(*args):
    """The control law (29), (32), (33), (39) and the flow (20) (:mod:`.law`)."""
    _load()
    return law_kernel(*args)


def congruence_kernel(P, M, dM, grad_V, coriolis, H):
    """(PᵀMP, ∂M_θ/∂θ, Pᵀ∇V, PᵀHP) of a change of coordinates r = Pθ (``dM`` as Coriolis
    matrices C(q, e_j) with ``coriolis``; H = ∂∇V/∂r, or empty)."""
    _load()
    return congruence_kernel(P, M, dM, grad_V, coriolis, H)


def mass_derivatives_kernel(*args):
    """(M, ∂M/∂q, ∂∇V/∂q) of a kinematic tree from one pass of forward kinematics
    (:mod:`isstrack_pin.kernels.kinematic_tree`)."""
    _load()
    return mass_derivatives_kernel(*args)


def mass_derivatives_state_kernel(*args):
    """:func:`mass_derivatives_kernel` and the tree's state (S, Y, F) at q
    (:mod:`isstrack_pin.kernels.kinematic_tree`)."""
    _load()
    return mass_derivatives_state_kernel(*args)


def congruent_terms_kernel(*args):
    """A kinematic tree's terms in coordinates θ with r = Pθ, in one call."""
    _load()
    return congruent_terms_kernel(*args)


def sinusoid_kernel(P, times):
    """A sinusoid's q_d, q̇_d, q̈_d at each of ``times`` as rows, shape (3k, n)."""
    _load()
    return sinusoid_kernel(P, times)


def torque_kernel(*args):
    """The sampled step's torque at the predicted mid-period (:mod:`.sampled_step`)."""
    _load()
    return torque_kernel(*args)


def step_kernel(*args):
    """The sampled step's Heun corrector, flow margin and torque in one call."""
    _load()
    return step_kernel(*args)


def exponential_step_kernel(*args):
    """The exponential scheme's observer update (ETD2RK), flow margin and torque in one call."""
    _load()
    return exponential_step_kernel(*args)


def exponential_torque_kernel(*args):
    """The exponential scheme's held torque after jumps (:mod:`.sampled_step`)."""
    _load()
    return exponential_torque_kernel(*args)


def tree_terms_kernel(*args):
    """(M without armature, ∂M/∂q, ∂∇V/∂q, ∇V) of a kinematic tree (:mod:`.kinematic_tree`)."""
    _load()
    return tree_terms_kernel(*args)


def sample_kernel(*args):
    """A whole sample of the exponential step from the measured q (:mod:`.sampled_step`)."""
    _load()
    return sample_kernel(*args)


def tree_geometry_kernel(*args):
    """The model's terms and geometry at q from a kinematic tree, into the caller's arrays
    (:func:`.momentum.tree_geometry_to`)."""
    _load()
    return tree_geometry_kernel(*args)


def closed_loop_kernel(*args):
    """The closed loop's flow ẏ = [q̇, q̈, ẋ_p] at (t, q, q̇, x_p), the terms and geometry
    into the caller's arrays (:func:`.continuous.closed_loop_to`)."""
    _load()
    return closed_loop_kernel(*args)


def stacked_tree_terms_kernel(*args):
    """The model's terms at each row of Q from a kinematic tree, into the caller's stacked
    arrays (:func:`.kinematic_tree.tree_model_terms_to`)."""
    _load()
    return stacked_tree_terms_kernel(*args)
