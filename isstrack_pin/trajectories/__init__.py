"""Reference trajectories q_d(t) with q̇_d(t) and q̈_d(t) (eq 7: twice differentiable): the
interface (:mod:`.base`), the kinds (the paper's eq (54), sinusoids, quintic moves, splines,
a user's function, Ruckig-timed waypoints (:mod:`.waypoints`), task-space paths of a frame
(:mod:`.paths`) through inverse kinematics (:mod:`.task_space`), refused or slowed near a
singularity (:mod:`.slowing`)) and the kinds ``isstrack run --trajectory`` offers
(:mod:`.registry`)."""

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
from .task_space import TaskSpaceTrajectory
from .waypoints import WaypointTrajectory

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
