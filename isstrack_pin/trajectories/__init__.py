"""Reference trajectories q_d(t) with q̇_d(t) and q̈_d(t) (eq 7: twice differentiable): the
interface (:mod:`.base`), the kinds (the paper's eq (54), sinusoids, quintic moves, splines,
a user's function, Ruckig-timed waypoints (:mod:`.waypoints`), task-space paths of a frame
(:mod:`.paths`) through inverse kinematics (:mod:`.task_space`), refused or slowed near a
singularity (:mod:`.slowing`)) and the kinds ``isstrack run --trajectory`` offers
(:mod:`.registry`)."""

from typing import TYPE_CHECKING, Any

from .base import Trajectory, TrajectorySample, check_joint_limits
from .callable import CallableTrajectory, as_trajectory
from .paper import PaperTrajectory
from .paths import CallablePath, CirclePath, LinePath, PathSample, PosePath, TaskPath
from .quintic import QuinticTrajectory
from .registry import (
    TrajectoryKind,
    TrajectoryOptions,
    register_trajectory_kind,
    trajectory_kind,
    trajectory_kinds,
    unregister_trajectory_kind,
)
from .sinusoid import SinusoidTrajectory
from .slowing import PathSlowing
from .spline import SplineTrajectory
from .waypoints import WaypointTrajectory

if TYPE_CHECKING:
    from .task_space import TaskSpaceTrajectory

__all__ = [
    "CallablePath",
    "CallableTrajectory",
    "CirclePath",
    "LinePath",
    "PaperTrajectory",
    "PathSample",
    "PathSlowing",
    "PosePath",
    "QuinticTrajectory",
    "SinusoidTrajectory",
    "SplineTrajectory",
    "TaskPath",
    "TaskSpaceTrajectory",
    "Trajectory",
    "TrajectoryKind",
    "TrajectoryOptions",
    "TrajectorySample",
    "WaypointTrajectory",
    "as_trajectory",
    "check_joint_limits",
    "register_trajectory_kind",
    "trajectory_kind",
    "trajectory_kinds",
    "unregister_trajectory_kind",
]


def __getattr__(name: str) -> Any:
    """:class:`~.task_space.TaskSpaceTrajectory` on first use: its module imports
    scipy.integrate (about 0.5 s), which a joint-space reference never needs."""
    if name == "TaskSpaceTrajectory":
        from .task_space import TaskSpaceTrajectory

        globals()[name] = TaskSpaceTrajectory
        return TaskSpaceTrajectory
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
