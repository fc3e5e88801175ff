"""Joint-space waypoints timed by Ruckig under velocity, acceleration and jerk limits.

Ruckig (extra ``references``) computes time-optimal, jerk-limited motions between two
kinematic states. Its community version plans *through* intermediate waypoints only with its
cloud service (no network here, none on most robots), so the trajectory is a chain of
rest-to-rest Ruckig motions, one per pair of consecutive waypoints: q_d passes through every
waypoint exactly, at rest, and q̇_d = q̈_d = 0 there, so q_d is C² across the joins (eq 7)
with a piecewise constant jerk. q_d, q̇_d and q̈_d are read from Ruckig's own polynomial
segments (``Trajectory.at_time``): exact, not differenced.

Online use (the reference changes target while the controller runs):
:meth:`WaypointTrajectory.retarget` replaces the plan after a time t by a new Ruckig plan that
starts from the old plan's full state (q_d, q̇_d, q̈_d) at t, Ruckig's online mode, so the
reference stays C² through the change.
"""

from __future__ import annotations

import bisect
import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._extras import require
from .._validation import Vector
from ..exceptions import TrajectoryError
from ..models.base import RobotModel
from .base import Trajectory, TrajectorySample

__all__ = ["WaypointTrajectory", "model_velocity_limits", "parse_limits", "read_waypoints_csv"]

_PURPOSE = "WaypointTrajectory (Ruckig timing)"


def _ruckig() -> Any:
    return require("ruckig", "references", _PURPOSE)


def _limit(value: ArrayLike, n: int, name: str) -> Vector:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise TrajectoryError(f"{name} needs 1 or {n} values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise TrajectoryError(f"{name} must be positive and finite, got {arr.tolist()}")
    return arr


def model_velocity_limits(model: RobotModel) -> Vector:
    """The URDF's ``<limit velocity>`` of every joint, shape (n,), rad/s or m/s.

    Raises:
        TrajectoryError: the model has none, or some joint has none (0 or infinite), naming
            the joints, so the user gives the limits instead.
    """
    limits = getattr(model, "velocity_limits", None)
    if limits is None:
        raise TrajectoryError(
            "this model has no URDF velocity limits; give max_velocity (--limits v,a,j)"
        )
    limits = np.asarray(limits, dtype=np.float64)
    names = model.joint_names
    bad = [name for name, v in zip(names, limits, strict=True) if not (np.isfinite(v) and v > 0)]
    if bad:
        raise TrajectoryError(
            f"the URDF gives no velocity limit for joint(s) {', '.join(bad)}; "
            "give max_velocity (--limits v,a,j)"
        )
    return limits


def parse_limits(text: str, model: RobotModel) -> tuple[Vector, Vector, Vector]:
    """``--limits``: ``urdf`` (URDF velocities, a = 5 rad/s², j = 50 rad/s³), ``urdf,A,J`` or
    ``V,A,J`` (each one value for every joint). Returns (v, a, j), each of shape (n,)."""
    parts = [p.strip() for p in str(text).split(",")]
    n = model.nv
    try:
        if parts[0].lower() == "urdf":
            if len(parts) not in (1, 3):
                raise ValueError
            a, j = (5.0, 50.0) if len(parts) == 1 else (float(parts[1]), float(parts[2]))
            v = model_velocity_limits(model)
        else:
            if len(parts) != 3:
                raise ValueError
            v_, a, j = (float(p) for p in parts)
            v = np.full(n, v_)
    except ValueError:
        raise TrajectoryError(
            f"--limits must be 'urdf', 'urdf,A,J' or 'V,A,J', got {text!r}"
        ) from None
    return (
        _limit(v, n, "max velocity"),
        _limit(a, n, "max acceleration"),
        _limit(j, n, "max jerk"),
    )


class WaypointTrajectory(Trajectory):
    """q_d(t) through joint-space waypoints, rest-to-rest Ruckig motions between them.

    Args:
        waypoints: configurations, shape (m, n), m ≥ 1 (rad or m); consecutive equal ones
            are one waypoint.
        max_velocity, max_acceleration, max_jerk: limits on |q̇_d|, |q̈_d|, |q⃛_d|, one value
            or shape (n,) (rad/s, rad/s², rad/s³).
        t0: time at which the motion leaves the first waypoint (s); q_d is held at the first
            waypoint before and at the last one after.
        model: if given, every waypoint is checked against its position limits.

    Attributes:
        t_final: time at which the last waypoint is reached (s).
        arrival_times: time at which each waypoint is reached, shape (m,).
    """

    def __init__(
        self,
        waypoints: ArrayLike,
        max_velocity: ArrayLike,
        max_acceleration: ArrayLike,
        max_jerk: ArrayLike,
        t0: float = 0.0,
        model: RobotModel | None = None,
    ) -> None:
        W = np.asarray(waypoints, dtype=np.float64)
        if W.ndim == 1:
            W = W[None, :]
        if W.ndim != 2 or W.shape[0] < 1 or W.shape[1] < 1:
            raise TrajectoryError(f"waypoints must have shape (m, n), got {W.shape}")
        if not np.all(np.isfinite(W)):
            raise TrajectoryError("waypoints must be finite numbers")
        if not np.isfinite(t0):
            raise TrajectoryError(f"t0 must be finite, got {t0}")
        self.n = int(W.shape[1])
        if model is not None:
            if model.nv != self.n:
                raise TrajectoryError(f"waypoints have {self.n} joints, the model {model.nv}")
            for k, w in enumerate(W):
                outside = model.joints_outside_limits(w)
                if outside:
                    raise TrajectoryError(
                        f"waypoint {k} is outside the position limits of joint(s) "
                        f"{', '.join(outside)}"
                    )
        self.max_velocity = _limit(max_velocity, self.n, "max_velocity")
        self.max_acceleration = _limit(max_acceleration, self.n, "max_acceleration")
        self.max_jerk = _limit(max_jerk, self.n, "max_jerk")
        self.waypoints = W.copy()
        self.t0 = float(t0)
        self._start = W[0].copy()
        self._ruckig = _ruckig()
        self._starts: list[float] = []  # start time of each Ruckig motion
        self._plans: list[Any] = []  # the ruckig.Trajectory objects
        self._end = W[0].copy()  # where q_d rests after the last motion
        zero = np.zeros(self.n)
        self.arrival_times = np.empty(W.shape[0])
        self.arrival_times[0] = self.t0
        self._t_end = self.t0
        self._append_chain(self.t0, (W[0], zero, zero), W[1:], self.arrival_times[1:])

    @classmethod
    def from_model(
        cls,
        model: RobotModel,
        waypoints: ArrayLike,
        max_acceleration: ArrayLike,
        max_jerk: ArrayLike,
        max_velocity: ArrayLike | None = None,
        t0: float = 0.0,
    ) -> WaypointTrajectory:
        """Through ``waypoints`` with the URDF's velocity limits (unless ``max_velocity``) and
        the given acceleration and jerk limits; waypoints checked against the joint limits."""
        v = model_velocity_limits(model) if max_velocity is None else max_velocity
        return cls(waypoints, v, max_acceleration, max_jerk, t0=t0, model=model)

    @property
    def t_final(self) -> float:
        return self._t_end

    # -- planning ------------------------------------------------------------------------
    def _motion(self, start: Sequence[Vector], target: Vector) -> Any:
        """One Ruckig motion from the state ``start`` = (q, q̇, q̈) to rest at ``target``."""
        rk = self._ruckig
        inp = rk.InputParameter(self.n)
        inp.current_position, inp.current_velocity, inp.current_acceleration = (
            [float(x) for x in a] for a in start
        )
        inp.target_position = [float(x) for x in target]
        inp.target_velocity = [0.0] * self.n
        inp.target_acceleration = [0.0] * self.n
        inp.max_velocity = self.max_velocity.tolist()
        inp.max_acceleration = self.max_acceleration.tolist()
        inp.max_jerk = self.max_jerk.tolist()
        plan = rk.Trajectory(self.n)
        try:
            result = rk.Ruckig(self.n).calculate(inp, plan)
        except RuntimeError as exc:  # ruckig.RuckigError: invalid input
            raise TrajectoryError(f"Ruckig refused the motion: {exc}".strip()) from None
        if result not in (rk.Result.Working, rk.Result.Finished):
            raise TrajectoryError(f"Ruckig found no motion ({result.name}) to {target.tolist()}")
        return plan

    def _append_chain(
        self, t: float, start: Sequence[Vector], targets: np.ndarray, arrivals: np.ndarray
    ) -> None:
        state = start
        for k, target in enumerate(targets):
            if np.array_equal(target, state[0]) and not np.any(state[1]) and not np.any(state[2]):
                arrivals[k] = t  # already there, at rest
                continue
            plan = self._motion(state, target)
            self._starts.append(t)
            self._plans.append(plan)
            t += float(plan.duration)
            arrivals[k] = t
            zero = np.zeros(self.n)
            state = (target, zero, zero)
        self._end = np.array(state[0], dtype=np.float64)
        self._t_end = t

    def retarget(self, t: float, waypoints: ArrayLike) -> np.ndarray:
        """Online mode: from time ``t`` on, go through ``waypoints`` (shape (m, n)) instead.

        The new plan starts from this trajectory's state (q_d, q̇_d, q̈_d) at ``t``, so q_d,
        q̇_d and q̈_d stay continuous; before ``t`` nothing changes. In a sampled loop call it
        at a sample time, before ``step(t, q)``, with ``t`` no earlier than the last sample
        (the step evaluates q_d at the sample and in the middle of the next hold period).

        Returns the arrival time of each new waypoint, shape (m,).
        """
        W = np.asarray(waypoints, dtype=np.float64)
        if W.ndim == 1:
            W = W[None, :]
        if W.ndim != 2 or W.shape[1] != self.n or W.shape[0] < 1:
            raise TrajectoryError(f"waypoints must have shape (m, {self.n}), got {W.shape}")
        if not (np.all(np.isfinite(W)) and np.isfinite(t)):
            raise TrajectoryError("t and the waypoints must be finite numbers")
        t = float(t)
        state = self.evaluate(t)
        keep = bisect.bisect_left(self._starts, t)  # the motions that start before t stay:
        del self._starts[keep:], self._plans[keep:]  # evaluate() uses them up to t only
        arrivals = np.empty(W.shape[0])
        self._append_chain(t, state, W, arrivals)
        self.waypoints = np.vstack([self.waypoints, W])
        return arrivals

    # -- evaluation ----------------------------------------------------------------------
    def evaluate(self, t: float) -> TrajectorySample:
        k = bisect.bisect_right(self._starts, t) - 1
        if k < 0:  # before the first motion: at the first waypoint
            return self._start.copy(), np.zeros(self.n), np.zeros(self.n)
        tau = t - self._starts[k]
        if k == len(self._plans) - 1 and tau >= float(self._plans[k].duration):
            return self._end.copy(), np.zeros(self.n), np.zeros(self.n)
        return self._state(k, tau)

    def _state(self, k: int, tau: float) -> TrajectorySample:
        plan = self._plans[k]
        tau = min(max(tau, 0.0), float(plan.duration))
        q, v, a = plan.at_time(tau)
        return (
            np.array(q, dtype=np.float64),
            np.array(v, dtype=np.float64),
            np.array(a, dtype=np.float64),
        )


def read_waypoints_csv(path: str | Path, joint_names: Sequence[str]) -> np.ndarray:
    """Waypoints from a CSV file: one configuration per row, n numbers (rad or m). A first
    row of joint names is a header: its columns are put in the order of ``joint_names``.
    Returns shape (m, n)."""
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and any(x.strip() for x in r)]
    except OSError as exc:
        raise TrajectoryError(f"cannot read {path}: {exc.strerror or exc}") from None
    if not rows:
        raise TrajectoryError(f"{path} has no waypoints")
    n = len(joint_names)
    order = list(range(n))
    try:
        [float(x) for x in rows[0]]
    except ValueError:
        header = [h.strip() for h in rows.pop(0)]
        missing = [j for j in joint_names if j not in header]
        if missing or len(header) != n:
            raise TrajectoryError(
                f"{path}: the header must name the {n} joints {', '.join(joint_names)}; "
                f"got {', '.join(header)}"
            ) from None
        order = [header.index(j) for j in joint_names]
    try:
        W = np.array([[float(r[k]) for k in order] for r in rows if len(r) == n])
    except ValueError as exc:
        raise TrajectoryError(f"{path}: {exc}") from None
    if W.shape != (len(rows), n):
        raise TrajectoryError(f"{path}: every row needs {n} numbers (one per joint)")
    return W
