"""The trajectory kinds ``isstrack run --trajectory KIND`` offers, one entry per kind.

An entry names the kind, says in a few words what it is (the CLI's help is built from these
words) and builds the reference from the options the command line gives
(:class:`TrajectoryOptions`: centre configuration, sine amplitude and frequency, quintic goal
offset, final time; the robot, a waypoint file and limits; a frame, a centre point, radius
and period, a file of poses, refusing or slowing near a singularity). ``center="point"``
marks a task-space kind: its ``--center`` is a point x, y, z of the world, not a
configuration. A new kind is one function and one :func:`register_trajectory_kind` call;
``isstrack run``'s ``--trajectory`` choices and help follow.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validation import Vector
from ..exceptions import ConfigurationError
from ..models.base import RobotModel
from .base import Trajectory
from .paths import CirclePath, PosePath, TaskPath, read_path_csv
from .quintic import QuinticTrajectory
from .sinusoid import SinusoidTrajectory

__all__ = [
    "TrajectoryKind",
    "TrajectoryOptions",
    "register_trajectory_kind",
    "trajectory_kind",
    "trajectory_kinds",
    "unregister_trajectory_kind",
]


@dataclass(frozen=True)
class TrajectoryOptions:
    """What the command line gives a kind to build its reference from.

    Attributes:
        center: centre (sine, hold) or start (quintic) configuration, shape (n,) (rad or m).
        amplitude: sine amplitude (rad or m).
        frequency: sine frequency (Hz).
        goal_offset: quintic goal = centre + this offset on every joint (rad or m).
        t_end: final time of the run (s).
        model: the robot (waypoint limits from its URDF, inverse kinematics).
        waypoints: a CSV file of joint-space waypoints (``waypoints``).
        limits: ``urdf``, ``urdf,A,J`` or ``V,A,J`` (``waypoints``; see
            :func:`~isstrack_pin.trajectories.waypoints.parse_limits`).
        frame: the task frame (``line``, ``circle``, ``path``; default the end effector).
        point: the centre of the circle or line, shape (3,), m (default: so that the path
            starts where the frame is at ``center``).
        radius: circle radius, half the line's length (m).
        period: one turn of the circle, one back-and-forth of the line (s).
        path: a CSV file of poses (``path``; see
            :func:`~isstrack_pin.trajectories.paths.read_path_csv`).
        t_margin: the inverse kinematics is solved up to ``t_end + t_margin`` (a sampled
            loop evaluates q_d half a period past its last sample).
        near_singularity: ``"refuse"`` or ``"slow"`` (``line``, ``circle``, ``path``; see
            :class:`~isstrack_pin.trajectories.task_space.TaskSpaceTrajectory`): a slowed
            path covers less than ``t_end + t_margin`` of its own time in the run.
    """

    center: Vector
    amplitude: float
    frequency: float
    goal_offset: float
    t_end: float
    model: RobotModel | None = None
    waypoints: str | None = None
    limits: str = "urdf"
    frame: str | None = None
    point: Vector | None = None
    radius: float = 0.1
    period: float = 5.0
    path: str | None = None
    t_margin: float = 0.5
    near_singularity: str = "refuse"

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.center.shape[0])


@dataclass(frozen=True)
class TrajectoryKind:
    """One kind: its name on the command line, its help words and its builder;
    ``center`` says what ``--center`` is for it (``"configuration"`` or ``"point"``)."""

    name: str
    help: str
    build: Callable[[TrajectoryOptions], Trajectory]
    center: str = "configuration"


_KINDS: dict[str, TrajectoryKind] = {}


def register_trajectory_kind(
    name: str,
    build: Callable[[TrajectoryOptions], Trajectory],
    help: str,
    center: str = "configuration",
) -> TrajectoryKind:
    """Add the kind ``name`` (built by ``build(options)``), after the kinds already there;
    ``center="point"`` for a task-space kind (``--center x,y,z``).

    Raises:
        ConfigurationError: ``name`` is empty or taken, or ``center`` is neither.
    """
    if not isinstance(name, str) or not name or name != name.strip():
        raise ConfigurationError(f"a trajectory kind needs a non-empty name, got {name!r}")
    if name in _KINDS:
        raise ConfigurationError(f"trajectory kind {name!r} is registered already")
    if center not in ("configuration", "point"):
        raise ConfigurationError(f"center must be 'configuration' or 'point', got {center!r}")
    kind = TrajectoryKind(name, str(help), build, center)
    _KINDS[name] = kind
    return kind


def unregister_trajectory_kind(name: str) -> TrajectoryKind:
    """Remove the kind ``name`` and return its entry."""
    return _KINDS.pop(trajectory_kind(name).name)


def trajectory_kind(name: str) -> TrajectoryKind:
    """The kind ``name``; a :class:`ConfigurationError` listing the kinds if there is none."""
    try:
        return _KINDS[name]
    except (KeyError, TypeError):
        raise ConfigurationError(
            f"unknown trajectory kind {name!r}; choose from {', '.join(_KINDS)}"
        ) from None


def trajectory_kinds() -> tuple[TrajectoryKind, ...]:
    """The registered kinds, in registration order (the first is ``isstrack run``'s default)."""
    return tuple(_KINDS.values())


# -- the kinds the library brings ------------------------------------------------------------
def _sine(o: TrajectoryOptions) -> Trajectory:
    """q_d,i = c_i + A sin(2πf t + φ_i), phases spread evenly over [0, π]."""
    return SinusoidTrajectory(
        o.center, amplitude=o.amplitude, frequency=o.frequency, phase=np.linspace(0, np.pi, o.n)
    )


def _quintic(o: TrajectoryOptions) -> Trajectory:
    """From c at t = 0 to c + offset at max(t_end/2, 0.5 s), then held."""
    return QuinticTrajectory(o.center, o.center + o.goal_offset, 0.0, max(o.t_end / 2, 0.5))


def _hold(o: TrajectoryOptions) -> Trajectory:
    """q_d = c for all t."""
    return SinusoidTrajectory(o.center, amplitude=0.0)


def _robot(o: TrajectoryOptions, kind: str) -> RobotModel:
    if o.model is None:
        raise ConfigurationError(f"trajectory kind {kind!r} needs the robot (options.model)")
    return o.model


def _waypoints(o: TrajectoryOptions) -> Trajectory:
    """Through the rows of ``--waypoints FILE.csv``, timed by Ruckig under ``--limits``."""
    from .waypoints import WaypointTrajectory, parse_limits, read_waypoints_csv

    model = _robot(o, "waypoints")
    if o.waypoints is None:
        raise ConfigurationError("--trajectory waypoints needs --waypoints FILE.csv")
    W = read_waypoints_csv(o.waypoints, model.joint_names)
    v, a, j = parse_limits(o.limits, model)
    return WaypointTrajectory(W, v, a, j, model=model)


def _task(o: TrajectoryOptions, kind: str, path: TaskPath, frame: str) -> Trajectory:
    from .task_space import TaskSpaceTrajectory

    return TaskSpaceTrajectory(
        _robot(o, kind),
        frame,
        path,
        (0.0, o.t_end + o.t_margin),
        q_start=o.center,
        near_singularity=o.near_singularity,
    )


def _frame_and_start(o: TrajectoryOptions, kind: str) -> tuple[str, Vector]:
    """The task frame and its world position at the centre configuration."""
    model = _robot(o, kind)
    frame_position = getattr(model, "frame_position", None)
    if frame_position is None:
        raise ConfigurationError(f"trajectory kind {kind!r} needs a robot loaded from a URDF")
    frame = o.frame or model.end_effector_frame()  # type: ignore[attr-defined]
    return frame, frame_position(o.center, frame)


def _circle(o: TrajectoryOptions) -> Trajectory:
    """A horizontal circle of ``--radius`` about ``--center`` (default: through the frame's
    start position, the centre −radius along x from it), one turn per ``--period``."""
    frame, p0 = _frame_and_start(o, "circle")
    c = p0 - np.array([o.radius, 0.0, 0.0]) if o.point is None else o.point
    return _task(o, "circle", CirclePath(c, o.radius, o.period), frame)


def _line(o: TrajectoryOptions) -> Trajectory:
    """Back and forth along x between ``--center`` ± ``--radius`` (default: starting at the
    frame's start position), at rest at both ends, one back-and-forth per ``--period``."""
    frame, p0 = _frame_and_start(o, "line")
    half = np.array([o.radius, 0.0, 0.0])
    c = p0 + half if o.point is None else o.point
    ends = [c - half, c + half]
    legs = int(np.ceil((o.t_end + o.t_margin) / (o.period / 2))) + 1
    times = np.arange(legs + 1) * (o.period / 2)
    return _task(o, "line", PosePath(times, [ends[k % 2] for k in range(legs + 1)]), frame)


def _path(o: TrajectoryOptions) -> Trajectory:
    """Through the poses of ``--path FILE.csv`` (t,x,y,z[,qx,qy,qz,qw])."""
    frame, _ = _frame_and_start(o, "path")
    if o.path is None:
        raise ConfigurationError("--trajectory path needs --path FILE.csv")
    return _task(o, "path", read_path_csv(o.path), frame)


register_trajectory_kind("sine", _sine, "per-joint sinusoids")
register_trajectory_kind("quintic", _quintic, "rest-to-rest move")
register_trajectory_kind("hold", _hold, "constant")
register_trajectory_kind(
    "waypoints", _waypoints, "through --waypoints FILE.csv, Ruckig-timed under --limits"
)
register_trajectory_kind(
    "circle", _circle, "--frame on a circle (--center x,y,z --radius --period)", center="point"
)
register_trajectory_kind(
    "line", _line, "--frame back and forth on a line (--center, --radius, --period)", "point"
)
register_trajectory_kind("path", _path, "--frame through the poses of --path FILE.csv", "point")
