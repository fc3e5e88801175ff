"""Designs of a sweep: grids (cartesian products) and seeded random samples of the gains
κ, α, kp, kd (:data:`~isstrack_pin.scenario.GAIN_NAMES`).

Random designs draw each gain log-uniformly when its range spans at least a decade
(hi/lo ≥ 10), uniformly otherwise, from ``numpy.random.default_rng(seed)`` row by row, so the
same seed with a larger N extends the same sample.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence

import numpy as np

from .exceptions import ConfigurationError
from .scenario import GAIN_NAMES

__all__ = ["Point", "check_gain", "design_points", "grid_points", "random_points"]

#: One gain set: name (of GAIN_NAMES) → value.
Point = dict[str, float]


def _check_name(name: str) -> str:
    if name not in GAIN_NAMES:
        raise ConfigurationError(f"unknown parameter {name!r}; choose from {', '.join(GAIN_NAMES)}")
    return name


def check_gain(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(v) or v <= 0:
        raise ConfigurationError(f"{name} must be a positive gain, got {value!r}")
    return v


def grid_points(grid: Mapping[str, Sequence[float]]) -> list[Point]:
    """The cartesian product of per-gain value lists, first name varying slowest."""
    names = [_check_name(k) for k in grid]
    values = []
    for name in names:
        vals = [check_gain(name, v) for v in grid[name]]
        if not vals:
            raise ConfigurationError(f"the grid of {name} has no values")
        values.append(vals)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*values)]


def random_points(n: int, ranges: Mapping[str, tuple[float, float]], seed: int = 0) -> list[Point]:
    """``n`` points drawn from ``ranges`` (name → (lo, hi)): log-uniform where hi/lo ≥ 10,
    uniform otherwise; reproducible from ``seed`` (row-major, so a larger ``n`` extends)."""
    if int(n) != n or n < 1:
        raise ConfigurationError(f"the number of random runs must be a positive integer, got {n}")
    if not ranges:
        raise ConfigurationError("a random design needs at least one range (NAME=lo:hi)")
    names = [_check_name(k) for k in ranges]
    lo = np.array([check_gain(k, ranges[k][0]) for k in names])
    hi = np.array([check_gain(k, ranges[k][1]) for k in names])
    for k, a, b in zip(names, lo, hi, strict=True):
        if a >= b:
            raise ConfigurationError(f"the range of {k} needs lo < hi, got {a:g}:{b:g}")
    u = np.random.default_rng(seed).random((int(n), len(names)))
    log = hi / lo >= 10.0
    vals = np.where(log, lo * (hi / lo) ** u, lo + (hi - lo) * u)
    return [{k: float(v) for k, v in zip(names, row, strict=True)} for row in vals]


def design_points(
    base: Mapping[str, float],
    grid: Mapping[str, Sequence[float]] | None = None,
    random: int | None = None,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    seed: int = 0,
) -> list[Point]:
    """Complete points (every name of GAIN_NAMES): the grid × the random sample, the gains in
    neither taken from ``base``. Without grid and random: the single point ``base``."""
    grid, ranges = dict(grid or {}), dict(ranges or {})
    both = set(grid) & set(ranges)
    if both:
        raise ConfigurationError(f"{', '.join(sorted(both))} given both a grid and a range")
    if ranges and not random:
        raise ConfigurationError("ranges need a number of random runs (--random N)")
    if random and not ranges:
        raise ConfigurationError("a random design needs at least one range (NAME=lo:hi)")
    g = grid_points(grid) if grid else [{}]
    r = random_points(random, ranges, seed) if random else [{}]
    full = {k: check_gain(k, base[k]) for k in GAIN_NAMES}
    return [dict(full, **a, **b) for a in g for b in r]
