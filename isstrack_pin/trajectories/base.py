"""Reference trajectories q_d(t) with q̇_d(t) and q̈_d(t) (eq 7: twice differentiable).

Every trajectory maps a time t in s to ``(q_d, qd_dot, qd_ddot)``, three arrays of
shape (n,) (rad, rad/s, rad/s² for revolute joints).
"""

from __future__ import annotations

import math
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import make_interp_spline

from .. import kernels as _kernels
from .._validation import Vector, as_positive, as_vector
from ..exceptions import TrajectoryError, TrajectoryLimitWarning
from ..models.base import RobotModel

__all__ = [
    "CallableTrajectory",
    "PaperTrajectory",
    "QuinticTrajectory",
    "SinusoidTrajectory",
    "SplineTrajectory",
    "Trajectory",
    "as_trajectory",
    "check_joint_limits",
]

TrajectorySample = tuple[Vector, Vector, Vector]


class Trajectory(ABC):
    """A twice-differentiable reference q_d(t) ∈ ℝⁿ."""

    #: Dimension n.
    n: int

    @abstractmethod
    def evaluate(self, t: float) -> TrajectorySample:
        """(q_d(t), q̇_d(t), q̈_d(t)), each of shape (n,)."""

    def __call__(self, t: float) -> TrajectorySample:
        return self.evaluate(t)

    def evaluate_stacked(self, *times: float) -> np.ndarray:
        """:meth:`evaluate` at each time, stacked as the rows of one array of shape (3k, n)
        for k times: q_d(t1), q̇_d(t1), q̈_d(t1), q_d(t2), … (what the compiled law and the
        sampled step take, which needs the sample and the middle of the hold period;
        subclasses may share the work)."""
        return np.array([x for t in times for x in self.evaluate(t)], dtype=np.float64)

    def positions(self, t: ArrayLike) -> np.ndarray:
        """q_d at each time of ``t``, shape (len(t), n)."""
        return np.array([self.evaluate(float(s))[0] for s in np.atleast_1d(t)])


class PaperTrajectory(Trajectory):
    """q_d = [sin t, cos 2t] of eq (54) (absolute link angles of the 2-link arm)."""

    n = 2

    def evaluate(self, t: float) -> TrajectorySample:
        q, qd, qdd = self.evaluate_stacked(t)
        return q, qd, qdd

    def evaluate_stacked(self, *times: float) -> np.ndarray:
        rows = []
        for t in times:
            s, c, s2, c2 = math.sin(t), math.cos(t), math.sin(2 * t), math.cos(2 * t)
            rows += [(s, c2), (c, -2 * s2), (-s, -4 * c2)]
        return np.array(rows)


class SinusoidTrajectory(Trajectory):
    """q_d,i(t) = offset_i + amplitude_i · sin(2π frequency_i · t + phase_i).

    Args:
        offset: centre configuration, shape (n,).
        amplitude: rad (or m), scalar or shape (n,).
        frequency: Hz, scalar or shape (n,).
        phase: rad, scalar or shape (n,).
    """

    def __init__(
        self,
        offset: ArrayLike,
        amplitude: ArrayLike = 0.2,
        frequency: ArrayLike = 0.2,
        phase: ArrayLike = 0.0,
    ):
        offset = np.atleast_1d(np.asarray(offset, dtype=np.float64))
        self.n = offset.shape[0]
        self.offset = as_vector(offset, self.n, "offset", TrajectoryError)
        self.amplitude = as_vector(
            np.broadcast_to(amplitude, (self.n,)), self.n, "amplitude", TrajectoryError
        )
        freq = as_vector(
            np.broadcast_to(frequency, (self.n,)), self.n, "frequency", TrajectoryError
        )
        self.omega = 2 * np.pi * freq
        self.phase = as_vector(np.broadcast_to(phase, (self.n,)), self.n, "phase", TrajectoryError)
        self._a_omega = self.amplitude * self.omega  # the products of q̇_d and q̈_d, formed once
        self._a_omega2 = -self._a_omega * self.omega
        # ω, φ, offset and amplitude stacked for evaluate_stacked's kernel
        self._parameters = np.stack([self.omega, self.phase, self.offset, self.amplitude])

    def evaluate(self, t: float) -> TrajectorySample:
        arg = self.omega * t + self.phase
        s = np.sin(arg)
        return self.offset + self.amplitude * s, self._a_omega * np.cos(arg), self._a_omega2 * s

    def evaluate_stacked(self, *times: float) -> np.ndarray:
        if _kernels.AVAILABLE and _kernels.usable():
            return _kernels.sinusoid_kernel(self._parameters, np.array(times, dtype=np.float64))
        return super().evaluate_stacked(*times)


class QuinticTrajectory(Trajectory):
    """Rest-to-rest quintic (minimum-jerk) move from ``q_start`` at ``t0`` to ``q_goal`` at ``t1``.

    Velocity and acceleration vanish at both ends; the trajectory holds its end points
    outside [t0, t1], so it is C² everywhere.
    """

    def __init__(self, q_start: ArrayLike, q_goal: ArrayLike, t0: float = 0.0, t1: float = 2.0):
        q_start = np.atleast_1d(np.asarray(q_start, dtype=np.float64))
        self.n = q_start.shape[0]
        self.q_start = as_vector(q_start, self.n, "q_start", TrajectoryError)
        self.q_goal = as_vector(q_goal, self.n, "q_goal", TrajectoryError)
        self.t0 = float(t0)
        self.duration = as_positive(float(t1) - self.t0, "t1 - t0", TrajectoryError)

    def evaluate(self, t: float) -> TrajectorySample:
        T = self.duration
        s = min(max((t - self.t0) / T, 0.0), 1.0)
        h = 10 * s**3 - 15 * s**4 + 6 * s**5
        dh = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
        ddh = (60 * s - 180 * s**2 + 120 * s**3) / T**2
        dq = self.q_goal - self.q_start
        return self.q_start + h * dq, dh * dq, ddh * dq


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
        rest = [(1, np.zeros(self.n)), (2, np.zeros(self.n))]
        self._spline = make_interp_spline(times, waypoints, k=5, axis=0, bc_type=(rest, rest))
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)

    def evaluate(self, t: float) -> TrajectorySample:
        if t <= self.t0 or t >= self.t1:
            end = self.t0 if t <= self.t0 else self.t1
            return self._spline(end), np.zeros(self.n), np.zeros(self.n)
        return self._spline(t), self._d1(t), self._d2(t)


class CallableTrajectory(Trajectory):
    """A user function of t returning ``(q_d, q̇_d, q̈_d)``, or ``q_d`` alone.

    When the function returns q_d alone, q̇_d and q̈_d are central finite differences with
    step ``h`` (s); supply the derivatives for exact feed-forward.
    """

    def __init__(self, func: Callable[[float], object], n: int, h: float = 1e-4):
        self.func = func
        self.n = int(n)
        self.h = as_positive(h, "h", TrajectoryError)

    def _q(self, t: float) -> Vector:
        out: Any = self.func(t)
        if isinstance(out, tuple):
            out = out[0]
        return as_vector(out, self.n, "q_d(t)", TrajectoryError)

    def evaluate(self, t: float) -> TrajectorySample:
        out = self.func(t)
        if isinstance(out, tuple) and len(out) == 3:
            return tuple(
                as_vector(o, self.n, name, TrajectoryError)
                for o, name in zip(out, ("q_d", "qd_dot", "qd_ddot"), strict=True)
            )  # type: ignore[return-value]
        q = self._q(t)
        qp, qm = self._q(t + self.h), self._q(t - self.h)
        return q, (qp - qm) / (2 * self.h), (qp - 2 * q + qm) / self.h**2


def as_trajectory(obj: Trajectory | Callable[[float], object], n: int) -> Trajectory:
    """``obj`` as a :class:`Trajectory` of dimension ``n`` (wrapping plain callables)."""
    traj = obj if isinstance(obj, Trajectory) else None
    if traj is None:
        if not callable(obj):
            raise TrajectoryError(
                f"a trajectory must be a Trajectory or a callable of t, got {type(obj).__name__}"
            )
        traj = CallableTrajectory(obj, n)
    if traj.n != n:
        raise TrajectoryError(f"the trajectory has dimension {traj.n} but the robot has {n} joints")
    q, qd, qdd = traj.evaluate(0.0)
    for name, val in (("q_d(0)", q), ("qd_dot(0)", qd), ("qd_ddot(0)", qdd)):
        as_vector(val, n, name, TrajectoryError)
    return traj


def check_joint_limits(
    traj: Trajectory, model: RobotModel, t0: float, t1: float, samples: int = 500
) -> list[tuple[str, float]]:
    """Warn (:class:`TrajectoryLimitWarning`) where q_d leaves the model's joint limits.

    Returns the (joint name, first time) pairs found on ``samples`` uniform times in [t0, t1].
    """
    found: dict[str, float] = {}
    for t in np.linspace(t0, t1, samples):
        for name in model.joints_outside_limits(traj.evaluate(float(t))[0]):
            found.setdefault(name, float(t))
    for name, t in found.items():
        warnings.warn(
            f"the reference leaves the position limits of joint {name!r} at t = {t:.3f} s",
            TrajectoryLimitWarning,
            stacklevel=2,
        )
    return list(found.items())
