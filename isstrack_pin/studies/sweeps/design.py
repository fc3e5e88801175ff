"""Designs of a sweep: grids (cartesian products) and seeded random samples of the gains
κ, α, kp, kd (:data:`~isstrack_pin.studies.sweeps.scenario.GAIN_NAMES`), and grids of the
``controller`` (names from :func:`~isstrack_pin.studies.sweeps.scenario.sweep_controllers`;
not numeric, so never sampled).

Random designs draw each gain log-uniformly when its range spans at least a decade
(hi/lo ≥ 10), uniformly otherwise, from ``numpy.random.default_rng(seed)`` row by row, so the
same seed with a larger N extends the same sample.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...exceptions import ConfigurationError
from .scenario import DEFAULT_CONTROLLER, GAIN_NAMES, check_controller, sweep_controllers

__all__ = [
    "CONTROLLER",
    "PARAMETERS",
    "Point",
    "check_gain",
    "check_parameter",
    "complete_point",
    "design_points",
    "grid_points",
    "random_points",
]

#: The name of the non-numeric parameter: the closed loop's controller.
CONTROLLER = "controller"
#: The names a design can vary: the controller and the gains.
PARAMETERS: tuple[str, ...] = (CONTROLLER, *GAIN_NAMES)

#: One parameter set: name (of PARAMETERS) → value (a str for the controller, else a float).
Point = dict[str, Any]


def _check_name(name: str) -> str:
    if name not in PARAMETERS:
        raise ConfigurationError(f"unknown parameter {name!r}; choose from {', '.join(PARAMETERS)}")
    return name


def check_parameter(name: str, value: Any) -> Any:
    """A valid value of ``name``: a controller name, or a positive finite gain."""
    if name == CONTROLLER:
        return check_controller(value)
    return check_gain(name, value)


def check_gain(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(v) or v <= 0:
        raise ConfigurationError(f"{name} must be a positive gain, got {value!r}")
    return v


def grid_points(grid: Mapping[str, Sequence[Any]]) -> list[Point]:
    """The cartesian product of per-name value lists, first name varying slowest."""
    names = [_check_name(k) for k in grid]
    values = []
    for name in names:
        raw = [grid[name]] if isinstance(grid[name], str) else grid[name]
        vals = [check_parameter(name, v) for v in raw]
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
    if CONTROLLER in names:
        raise ConfigurationError(
            "controller is not numeric and cannot be sampled: give it as a grid "
            f"(--grid controller=NAME,...; NAME from {', '.join(sweep_controllers())})"
        )
    lo = np.array([check_gain(k, ranges[k][0]) for k in names])
    hi = np.array([check_gain(k, ranges[k][1]) for k in names])
    for k, a, b in zip(names, lo, hi, strict=True):
        if a >= b:
            raise ConfigurationError(f"the range of {k} needs lo < hi, got {a:g}:{b:g}")
    u = np.random.default_rng(seed).random((int(n), len(names)))
    log = hi / lo >= 10.0
    vals = np.where(log, lo * (hi / lo) ** u, lo + (hi - lo) * u)
    return [{k: float(v) for k, v in zip(names, row, strict=True)} for row in vals]


def complete_point(point: Mapping[str, Any], base: Mapping[str, Any], controller: bool) -> Point:
    """``point`` with every gain (missing ones from ``base``), checked; with ``controller``
    also the controller (missing: ``base``'s, else :data:`DEFAULT_CONTROLLER`)."""
    for k in point:
        _check_name(k)
    full: dict[str, Any] = {k: check_gain(k, point.get(k, base[k])) for k in GAIN_NAMES}
    if controller:
        name = point.get(CONTROLLER, base.get(CONTROLLER, DEFAULT_CONTROLLER))
        full = {CONTROLLER: check_controller(name), **full}
    return full


def design_points(
    base: Mapping[str, Any],
    grid: Mapping[str, Sequence[Any]] | None = None,
    random: int | None = None,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    seed: int = 0,
) -> list[Point]:
    """Complete points (every name of GAIN_NAMES, and ``controller`` if the grid or ``base``
    names it): the grid × the random sample, the names in neither taken from ``base``.
    Without grid and random: the single point ``base``."""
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
    full = complete_point({}, base, CONTROLLER in grid or CONTROLLER in base)
    return [dict(full, **a, **b) for a in g for b in r]
