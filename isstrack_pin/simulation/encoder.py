"""What a joint encoder hands the controller: the true q plus noise, rounded to whole counts,
a whole number of samples late."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector
from ..exceptions import ConfigurationError

__all__ = ["Encoder"]


@dataclass
class Encoder:
    """What the controller reads: q + noise, rounded to whole counts, ``delay`` samples late.

    Args:
        n: number of joints.
        noise_std: standard deviation of white Gaussian noise per sample (rad or m; scalar or
            per joint), or None.
        resolution: one count in rad (or m), scalar or per joint, or None for no quantisation.
        delay: whole samples between the measurement and the controller (≥ 0).
        seed: seed of the noise (runs are reproducible).
    """

    n: int
    noise_std: ArrayLike | None = None
    resolution: ArrayLike | None = None
    delay: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        self._std = None if self.noise_std is None else self._per_joint(self.noise_std, "noise")
        self._res = None if self.resolution is None else self._per_joint(self.resolution, "count")
        if self._res is not None and np.any(self._res <= 0):
            raise ConfigurationError("the encoder resolution must be positive")
        if int(self.delay) != self.delay or self.delay < 0:
            raise ConfigurationError(
                f"delay must be a whole number of samples ≥ 0, got {self.delay}"
            )
        self._rng = np.random.default_rng(self.seed)
        self._fifo: deque[Vector] = deque(maxlen=int(self.delay) + 1)

    def _per_joint(self, value: ArrayLike, name: str) -> Vector:
        arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (self.n,)).copy()
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise ConfigurationError(f"the encoder {name} must be finite and ≥ 0, got {value!r}")
        return arr

    @classmethod
    def from_counts(cls, n: int, counts_per_rev: int, **kwargs) -> Encoder:
        """An encoder with ``counts_per_rev`` counts per revolution (2π/counts rad a count)."""
        if int(counts_per_rev) != counts_per_rev or counts_per_rev < 1:
            raise ConfigurationError(
                f"encoder counts per revolution must be a positive integer, got {counts_per_rev!r}"
            )
        return cls(n, resolution=2.0 * np.pi / counts_per_rev, **kwargs)

    def read(self, q: Vector) -> Vector:
        """The measurement the controller gets at this sample for the true q."""
        m = q if self._std is None else q + self._std * self._rng.standard_normal(self.n)
        if self._res is not None:
            m = np.round(m / self._res) * self._res
        if not self._fifo:  # before the first sample arrives, the delayed reading is the first
            self._fifo.extend([m] * int(self.delay + 1))
        self._fifo.append(m)
        return self._fifo[0].copy()
