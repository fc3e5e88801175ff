"""Compiled kernels of the fast path (optional: ``pip install "isstrack_pin[fast]"``, numba).

Each kernel does, in one call, what :mod:`isstrack_pin.geometry.momentum` and
:meth:`ISSTrackingController._law` do with a few dozen numpy calls, so that numpy's per-call
overhead on the small matrices of a robot disappears. The results equal the numpy path to
rounding (both are tested against :mod:`isstrack_pin.geometry.reference` to 1e-12). numba is
imported
on the first kernel call, not with the library, and its compilation is cached on disk in a
directory keyed on the version and the kernel sources (:mod:`isstrack_pin.kernels.cache`):
the first run after installing compiles for a few seconds, later runs load the machine code.
``ISSTRACK_NO_NUMBA=1`` disables the kernels.
"""

from __future__ import annotations

import importlib.util
import os
import warnings

__all__ = [
    "AVAILABLE",
    "congruence_kernel",
    "congruent_terms_kernel",
    "flow_margin_kernel",
    "geometry_kernel",
    "law_kernel",
    "mass_derivatives_kernel",
    "sinusoid_kernel",
    "step_kernel",
    "torque_kernel",
    "usable",
]

#: Whether the kernels are used (numba installed and not disabled).
AVAILABLE = importlib.util.find_spec("numba") is not None and not os.environ.get(
    "ISSTRACK_NO_NUMBA"
)


_LOADED = False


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


def _load() -> None:
    """Import the compiled kernels and put them in place of the stubs below."""
    global _LOADED
    from . import core as compiled
    from . import kinematic_tree as rigid_body
    from . import sampled_step as sampled

    globals().update(
        geometry_kernel=compiled.geometry_kernel,
        flow_margin_kernel=compiled.flow_margin_kernel,
        law_kernel=compiled.law_kernel,
        congruence_kernel=compiled.congruence_kernel,
        sinusoid_kernel=compiled.sinusoid_kernel,
        mass_derivatives_kernel=rigid_body.mass_derivatives_kernel,
        congruent_terms_kernel=rigid_body.congruent_terms_kernel,
        step_kernel=sampled.step_kernel,
        torque_kernel=sampled.torque_kernel,
    )
    _LOADED = True


def geometry_kernel(M, dM):  # replaced by the compiled kernel on first use
    """(λ, U, [Uᵀ, T, T⁻¹], X, √λ) with X[i] = Uᵀ(∂T⁻¹/∂qᵢ)U: (8) and (14) in M's eigenbasis."""
    _load()
    return geometry_kernel(M, dM)


def flow_margin_kernel(X, F, s, x_p, q, phi, kappa):
    """λ_min(φT − symm S̄(q, p̂)) − κ (20) at p̂ = x_p + φq."""
    _load()
    return flow_margin_kernel(X, F, s, x_p, q, phi, kappa)


def law_kernel(*args):
    """The rearranged control law (see :mod:`isstrack_pin.kernels.core`)."""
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
