"""A quintic interpolating spline through waypoints, at rest at both ends (scipy)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import TrajectoryError
from .base import Trajectory, TrajectorySample

__all__ = ["SplineTrajectory"]


class SplineTrajectory(Trajectory):
    """A quintic interpolating spline (scipy ``make_interp_spline``) through waypoints.

    Velocity and acceleration are zero at the first and last waypoint, and the spline holds
    its end points outside them, so q_d is C² on the whole real line (eq 7).

    Args:
        times: strictly increasing times in s, shape (m,), m ≥ 2.
        waypoints: configurations, shape (m, n).
    """

    def __init__(self, times: ArrayLike, waypoints: ArrayLike):
        times = np.asarray(times, dtype=np.float64)
        waypoints = np.asarray(waypoints, dtype=np.float64)
        if times.ndim != 1 or times.size < 2:
            raise TrajectoryError("times must be a 1-D array with at least two entries")
        if waypoints.ndim != 2 or waypoints.shape[0] != times.size:
            raise TrajectoryError(
                f"waypoints must have shape ({times.size}, n), got {waypoints.shape}"
            )
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(waypoints))):
            raise TrajectoryError("times and waypoints must be finite")
        if np.any(np.diff(times) <= 0):
            raise TrajectoryError("times must be strictly increasing")
        self.n = waypoints.shape[1]
        self.t0, self.t1 = float(times[0]), float(times[-1])
        if times.size < 3:  # a quintic with four end conditions needs ≥ 2 knots + interior room
            times = np.array([times[0], 0.5 * (times[0] + times[1]), times[1]])
            waypoints = np.array([waypoints[0], 0.5 * (waypoints[0] + waypoints[1]), waypoints[1]])
        from scipy.interpolate import make_interp_spline  # (0.3 s to import: when used)

        rest = [(1, np.zeros(self.n)), (2, np.zeros(self.n))]
        self._spline = make_interp_spline(times, waypoints, k=5, axis=0, bc_type=(rest, rest))
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)

    def evaluate(self, t: float) -> TrajectorySample:
        if t <= self.t0 or t >= self.t1:
            end = self.t0 if t <= self.t0 else self.t1
            return self._spline(end), np.zeros(self.n), np.zeros(self.n)
        return self._spline(t), self._d1(t), self._d2(t)
