"""Task-space paths of one frame: position (and optionally orientation) with its first two time
derivatives, exact. :class:`~isstrack_pin.trajectories.task_space.TaskSpaceTrajectory` turns
one into a joint-space reference through inverse kinematics.

A path maps a time t (s) to a :class:`PathSample`: the frame origin's world position p (m),
velocity ṗ (m/s), acceleration p̈ (m/s²), and, for a pose path, the frame's rotation R (3×3,
world from frame), its world angular velocity ω (rad/s) and ω̇ (rad/s²).
"""

from __future__ import annotations

import csv
from abc import ABC, abstractmethod
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import Matrix, Vector
from ..exceptions import TrajectoryError

__all__ = [
    "CallablePath",
    "CirclePath",
    "LinePath",
    "PathSample",
    "PosePath",
    "TaskPath",
    "read_path_csv",
]


class PathSample(NamedTuple):
    """One sample of a task-space path (world frame, SI units)."""

    position: Vector
    velocity: Vector
    acceleration: Vector
    rotation: Matrix | None = None
    angular_velocity: Vector | None = None
    angular_acceleration: Vector | None = None


class TaskPath(ABC):
    """A C² path of a frame in the world: position, or position and orientation."""

    #: True if the path prescribes the orientation too (a 6-D task), else position only (3-D).
    has_orientation: bool = False

    @abstractmethod
    def evaluate(self, t: float) -> PathSample:
        """The path and its first two time derivatives at t (s)."""

    def positions(self, t: ArrayLike) -> np.ndarray:
        """p at each time of ``t``, shape (len(t), 3), m."""
        return np.array([self.evaluate(float(s)).position for s in np.atleast_1d(t)])


def _vec3(value: ArrayLike, name: str) -> Vector:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise TrajectoryError(f"{name} must be 3 finite numbers (x, y, z), got {value!r}")
    return arr


def _positive(value: float, name: str) -> float:
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise TrajectoryError(f"{name} must be positive and finite, got {value}")
    return value


class CirclePath(TaskPath):
    """p(t) = c + r (cos θ u + sin θ v), θ = 2π (t − t0)/T + φ: a circle at constant speed
    2πr/T (position only).

    Args:
        center: c, shape (3,), m.
        radius: r > 0, m.
        period: T > 0, s (one turn).
        normal: the circle's plane normal (default z: a horizontal circle); the turn is
            counter-clockwise about it.
        start_direction: u, the direction from c to p(t0) (projected on the plane; default
            the world x axis, or y if the normal is along x).
        phase: φ, rad (default 0).
        t0: time of the angle φ (s).
    """

    def __init__(
        self,
        center: ArrayLike,
        radius: float,
        period: float,
        normal: ArrayLike = (0.0, 0.0, 1.0),
        start_direction: ArrayLike | None = None,
        phase: float = 0.0,
        t0: float = 0.0,
    ) -> None:
        self.center = _vec3(center, "center")
        self.radius = _positive(radius, "radius")
        self.period = _positive(period, "period")
        w = _vec3(normal, "normal")
        if np.linalg.norm(w) == 0:
            raise TrajectoryError("normal must not be zero")
        w = w / np.linalg.norm(w)
        if start_direction is None:
            start_direction = (1.0, 0.0, 0.0) if abs(w[0]) < 0.9 else (0.0, 1.0, 0.0)
        u = _vec3(start_direction, "start_direction")
        u = u - (u @ w) * w
        if np.linalg.norm(u) < 1e-9:
            raise TrajectoryError("start_direction must not be along the normal")
        self.u = u / np.linalg.norm(u)
        self.v = np.cross(w, self.u)
        self.normal = w
        self.omega = 2 * np.pi / self.period
        self.phase = float(phase)
        self.t0 = float(t0)

    def evaluate(self, t: float) -> PathSample:
        th = self.omega * (t - self.t0) + self.phase
        c, s = np.cos(th), np.sin(th)
        r, w = self.radius, self.omega
        radial = c * self.u + s * self.v
        tangent = -s * self.u + c * self.v
        return PathSample(self.center + r * radial, r * w * tangent, -r * w * w * radial)


def _quintic(tau: float) -> tuple[float, float, float]:
    """s, ds/dτ, d²s/dτ² of the rest-to-rest quintic 10τ³ − 15τ⁴ + 6τ⁵ on [0, 1]."""
    t2 = tau * tau
    return (
        t2 * tau * (10 - 15 * tau + 6 * t2),
        30 * t2 * (1 - 2 * tau + t2),
        60 * tau * (1 - 3 * tau + 2 * t2),
    )


class PosePath(TaskPath):
    """Through poses at given times: between two consecutive poses a straight line of the
    origin and a rotation about one fixed axis (geodesic, ``R_k exp(s log(R_kᵀR_{k+1}))``),
    both along the rest-to-rest quintic s(t), so the frame stops at each pose and the path is
    C² (ω = ṡ R_k φ_k, ω̇ = s̈ R_k φ_k with φ_k = log(R_kᵀR_{k+1}): exact). Held at the first
    pose before the first time and at the last after the last.

    Args:
        times: strictly increasing, shape (m,), m ≥ 2, s.
        positions: shape (m, 3), m.
        rotations: None (position only) or shape (m, 3, 3) rotation matrices (world from
            frame), or (m, 4) unit quaternions (x, y, z, w).
    """

    def __init__(
        self, times: ArrayLike, positions: ArrayLike, rotations: ArrayLike | None = None
    ) -> None:
        T = np.asarray(times, dtype=np.float64)
        P = np.asarray(positions, dtype=np.float64)
        if T.ndim != 1 or T.size < 2:
            raise TrajectoryError("a pose path needs at least two times")
        if P.shape != (T.size, 3):
            raise TrajectoryError(f"positions must have shape ({T.size}, 3), got {P.shape}")
        if not (np.all(np.isfinite(T)) and np.all(np.isfinite(P))):
            raise TrajectoryError("times and positions must be finite")
        if np.any(np.diff(T) <= 0):
            raise TrajectoryError("times must be strictly increasing")
        self.times, self.points = T, P
        self.rotations: np.ndarray | None = None
        self.has_orientation = rotations is not None
        if rotations is not None:
            R = np.asarray(rotations, dtype=np.float64)
            if R.shape == (T.size, 4):
                R = np.array([_quaternion_matrix(x) for x in R])
            if R.shape != (T.size, 3, 3) or not np.all(np.isfinite(R)):
                raise TrajectoryError(
                    f"rotations must have shape ({T.size}, 3, 3) or ({T.size}, 4), got {R.shape}"
                )
            for k, Rk in enumerate(R):
                if not (np.allclose(Rk.T @ Rk, np.eye(3), atol=1e-6) and np.linalg.det(Rk) > 0):
                    raise TrajectoryError(f"rotation {k} is not a rotation matrix")
            self.rotations = R
            self._axes = [R[k] @ pin.log3(R[k].T @ R[k + 1]) for k in range(T.size - 1)]

    def evaluate(self, t: float) -> PathSample:
        T = self.times
        k = int(np.clip(np.searchsorted(T, t, side="right") - 1, 0, T.size - 2))
        dt = T[k + 1] - T[k]
        tau = min(max((t - T[k]) / dt, 0.0), 1.0)
        s, ds, dds = _quintic(tau)
        ds, dds = ds / dt, dds / (dt * dt)
        d = self.points[k + 1] - self.points[k]
        p, v, a = self.points[k] + s * d, ds * d, dds * d
        if self.rotations is None:
            return PathSample(p, v, a)
        axis = self._axes[k]  # R_k φ_k, world
        R = pin.exp3(s * (self.rotations[k].T @ axis))
        return PathSample(p, v, a, self.rotations[k] @ R, ds * axis, dds * axis)


class LinePath(PosePath):
    """A straight line from ``start`` to ``end`` (m) in ``duration`` s from ``t0``, at rest at
    both ends (the quintic of :class:`PosePath`), position only."""

    def __init__(self, start: ArrayLike, end: ArrayLike, duration: float, t0: float = 0.0) -> None:
        a, b = _vec3(start, "start"), _vec3(end, "end")
        duration = _positive(duration, "duration")
        super().__init__([t0, t0 + duration], [a, b])


class CallablePath(TaskPath):
    """A user's path: ``func(t)`` returns ``(p, ṗ, p̈)`` (position only) or
    ``(p, ṗ, p̈, R, ω, ω̇)`` (pose, ``orientation=True``), each as in :class:`PathSample`.
    The derivatives must be exact (``TaskSpaceTrajectory`` differentiates nothing)."""

    def __init__(self, func: Callable[[float], tuple], orientation: bool = False) -> None:
        if not callable(func):
            raise TrajectoryError("CallablePath needs a callable of t")
        self.func = func
        self.has_orientation = bool(orientation)

    def evaluate(self, t: float) -> PathSample:
        try:
            out = tuple(self.func(t))
        except TrajectoryError:
            raise
        except Exception as exc:
            raise TrajectoryError(f"the path callable failed at t = {t:g}: {exc}") from exc
        need = 6 if self.has_orientation else 3
        if len(out) != need:
            raise TrajectoryError(f"the path callable must return {need} arrays, got {len(out)}")
        shapes = [(3,), (3,), (3,), (3, 3), (3,), (3,)][:need]
        arrays = [np.asarray(x, dtype=np.float64) for x in out]
        for x, shape in zip(arrays, shapes, strict=True):
            if x.shape != shape or not np.all(np.isfinite(x)):
                raise TrajectoryError(
                    f"the path callable returned shape {x.shape} (want {shape}) or a "
                    f"non-finite value at t = {t:g}"
                )
        return PathSample(*arrays)


def _quaternion_matrix(xyzw: Vector) -> Matrix:
    n = np.linalg.norm(xyzw)
    if not np.isfinite(n) or n < 1e-9:
        raise TrajectoryError(f"quaternion {xyzw.tolist()} has no direction")
    x, y, z, w = xyzw / n
    return np.asarray(pin.Quaternion(w, x, y, z).toRotationMatrix(), dtype=np.float64)


def read_path_csv(path: str | Path) -> PosePath:
    """A :class:`PosePath` from a CSV file with a header: ``t,x,y,z`` (position only) or
    ``t,x,y,z,qx,qy,qz,qw`` (pose; unit quaternion), one row per pose, s and m."""
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise TrajectoryError(f"cannot read {path}: {exc.strerror or exc}") from None
    if not rows:
        raise TrajectoryError(f"{path} is empty")
    header = [h.strip().lower() for h in rows[0]]
    if header not in (["t", "x", "y", "z"], ["t", "x", "y", "z", "qx", "qy", "qz", "qw"]):
        raise TrajectoryError(
            f"{path}: the header must be t,x,y,z or t,x,y,z,qx,qy,qz,qw, got {','.join(rows[0])}"
        )
    try:
        data = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=np.float64)
    except ValueError as exc:
        raise TrajectoryError(f"{path}: {exc}") from None
    if data.ndim != 2 or data.shape[1] != len(header):
        raise TrajectoryError(f"{path}: every row needs {len(header)} numbers")
    rot = data[:, 4:8] if data.shape[1] == 8 else None
    return PosePath(data[:, 0], data[:, 1:4], rot)
