"""What eq (1) needs beyond the rigid bodies, shared by the URDF and MJCF loaders: gravity,
the damping D0 and the input matrix G0."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import Matrix, as_matrix, as_spd_gain
from ..exceptions import ConfigurationError

__all__ = ["damping_and_input", "set_gravity"]


def set_gravity(model: pin.Model, gravity: float | None) -> None:
    """Set |g| in m/s² along −z (None keeps the model's)."""
    if gravity is None:
        return
    g = float(gravity)
    if not np.isfinite(g):
        raise ConfigurationError(f"gravity must be finite, got {gravity!r}")
    model.gravity.linear = np.array([0.0, 0.0, -g])


def damping_and_input(
    model: pin.Model, damping: ArrayLike | None, input_matrix: ArrayLike | None
) -> tuple[Matrix, Matrix]:
    """(D0, G0), shape (n, n) each: D0 from ``damping`` (scalar, per joint or matrix, N·m·s/rad)
    or the file's joint damping; G0 from ``input_matrix`` (invertible) or the identity."""
    n = model.nv
    D0: Matrix
    if damping is None:
        D0 = np.diag(np.asarray(model.damping, dtype=np.float64))
    else:
        D0 = as_spd_gain(damping, n, "damping", ConfigurationError, allow_zero=True)
    if input_matrix is None:
        return D0, np.eye(n)
    G0 = as_matrix(input_matrix, n, "input_matrix")
    if np.linalg.matrix_rank(G0) < n:
        raise ConfigurationError(
            "input_matrix G0 must be invertible (the system is fully actuated)"
        )
    return D0, G0
