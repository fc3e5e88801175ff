"""Shape and finiteness checks shared by every public entry point."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .exceptions import ConfigurationError

#: a real array of shape (n,) (float64 in practice; typed as any floating dtype because
#: numpy's stubs widen float64 to floating[Any] through most operations)
Vector = NDArray[np.floating[Any]]
#: a real array of shape (n, n) (or (..., n, n) where a docstring says so)
Matrix = NDArray[np.floating[Any]]


def as_vector(
    x: ArrayLike, n: int, name: str = "q", error: type[Exception] = ConfigurationError
) -> Vector:
    """Return ``x`` as a finite float64 vector of length ``n`` or raise ``error``."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,):
        if np.isfinite(x).all():  # the common case of a control loop: no conversion
            return x
        raise error(f"{name} contains NaN or inf: {x}")
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be a numeric vector of length {n}, got {x!r}") from exc
    if arr.ndim == 0 and n == 1:
        arr = arr.reshape(1)
    if arr.shape != (n,):
        raise error(f"{name} must have shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} contains NaN or inf: {arr}")
    return arr


def as_matrix(
    a: ArrayLike, n: int, name: str, error: type[Exception] = ConfigurationError
) -> Matrix:
    """Return ``a`` as a finite float64 (n, n) matrix or raise ``error``."""
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be a numeric ({n}, {n}) matrix") from exc
    if arr.shape != (n, n):
        raise error(f"{name} must have shape ({n}, {n}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} contains NaN or inf")
    return arr


def as_spd_gain(
    k: ArrayLike,
    n: int,
    name: str,
    error: type[Exception] = ConfigurationError,
    allow_zero: bool = False,
) -> Matrix:
    """A gain given as a scalar, a vector of diagonal entries or a symmetric matrix.

    Returns the (n, n) matrix; raises ``error`` unless it is symmetric positive definite
    (positive semidefinite with ``allow_zero``).
    """
    arr = np.asarray(k, dtype=np.float64) if not isinstance(k, np.ndarray) else k.astype(np.float64)
    mat: Matrix
    if arr.ndim == 0:
        mat = float(arr) * np.eye(n)
    elif arr.ndim == 1:
        mat = np.diag(as_vector(arr, n, name, error))
    else:
        mat = as_matrix(arr, n, name, error)
    if not np.all(np.isfinite(mat)):
        raise error(f"{name} contains NaN or inf")
    if not np.allclose(mat, mat.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(mat).max())):
        raise error(f"{name} must be symmetric")
    eig_min = float(np.linalg.eigvalsh(mat).min())
    if eig_min < 0.0 or (eig_min == 0.0 and not allow_zero):
        kind = "positive semidefinite" if allow_zero else "positive definite"
        raise error(f"{name} must be {kind}; its smallest eigenvalue is {eig_min:.3g}")
    return 0.5 * (mat + mat.T)


#: Default bound on the samples of one run (rate × duration): about an hour of the sampled
#: loop at the 0.3–0.4 ms per sample measured on a 7-DOF arm; a typo such as a control rate
#: of 1e9 Hz asks for 10¹⁰ and would otherwise run for weeks or run out of memory.
MAX_SAMPLES = 10_000_000


def sample_count(
    duration: float, rate: float, max_samples: float | None, what: str, rate_name: str
) -> int:
    """round(duration · rate), the samples a run computes; refused above ``max_samples``
    (None: no bound) with a message naming both factors and the way past."""
    n = round(duration * rate)
    if max_samples is not None and n > max_samples:
        raise ConfigurationError(
            f"{rate_name} × duration = {rate:g} Hz × {duration:g} s = {n:.3g} {what}, more "
            f"than max_samples = {max_samples:.3g}: lower the rate or the duration, or raise "
            "max_samples (None: no bound)"
        )
    return n


def as_positive(x: float, name: str, error: type[Exception] = ConfigurationError) -> float:
    """A finite, strictly positive scalar."""
    try:
        val = float(x)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be a positive number, got {x!r}") from exc
    if not np.isfinite(val) or val <= 0.0:
        raise error(f"{name} must be a finite positive number, got {x!r}")
    return val
