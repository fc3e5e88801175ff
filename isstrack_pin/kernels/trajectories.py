"""The compiled twin of :class:`~isstrack_pin.trajectories.sinusoid.SinusoidTrajectory`'s
stacked evaluation: q_d, q̇_d, q̈_d of per-joint sinusoids at several times in one call.
"""

from __future__ import annotations

import numpy as np

from ._linalg import jit_kernel as _jit

__all__ = ["sinusoid_kernel"]


@_jit
def sinusoid_kernel(P, times):
    """Rows q_d, q̇_d, q̈_d at each time, shape (3k, n), of q_d = offset + a sin(ωt + φ)
    with P = [ω, φ, offset, a], shape (4, n)."""
    n = P.shape[1]
    out = np.empty((3 * times.shape[0], n))
    for j in range(times.shape[0]):
        row, t = 3 * j, times[j]
        for i in range(n):
            w, a = P[0, i], P[3, i]
            arg = w * t + P[1, i]
            s, c = np.sin(arg), np.cos(arg)
            out[row, i] = P[2, i] + a * s
            out[row + 1, i] = a * w * c
            out[row + 2, i] = -a * w * w * s
    return out
