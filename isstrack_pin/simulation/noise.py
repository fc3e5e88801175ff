"""Measurement noise for the continuous-time simulators: a smooth Gaussian signal n(t) added
to the q the controller sees (the sampled loop's per-sample noise is its
:class:`~isstrack_pin.simulation.encoder.Encoder`'s)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline

from .._validation import Vector, as_positive
from ..exceptions import ConfigurationError

__all__ = ["MeasurementNoise"]


@dataclass
class MeasurementNoise:
    """Smooth Gaussian noise on q: a cubic spline through i.i.d. samples at ``rate`` Hz.

    Args:
        std: standard deviation in rad (scalar or per joint).
        n: number of joints.
        t_span: (t0, t1) the noise must cover.
        rate: sample rate of the underlying white sequence in Hz.
        seed: random seed (runs are reproducible).
    """

    std: ArrayLike
    n: int
    t_span: tuple[float, float]
    rate: float = 1000.0
    seed: int = 0

    def __post_init__(self) -> None:
        std = np.broadcast_to(np.asarray(self.std, dtype=np.float64), (self.n,))
        if not np.all(np.isfinite(std)) or np.any(std < 0):
            raise ConfigurationError(f"noise std must be finite and non-negative, got {self.std!r}")
        rate = as_positive(self.rate, "noise rate")
        t0, t1 = self.t_span
        times = np.arange(t0, t1 + 2.0 / rate, 1.0 / rate)
        samples = np.random.default_rng(self.seed).standard_normal((times.size, self.n)) * std
        self._spline = CubicSpline(times, samples, axis=0)

    def __call__(self, t: float) -> Vector:
        """n(t), shape (n,) (rad)."""
        return self._spline(t)
