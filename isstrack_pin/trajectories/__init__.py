"""Reference trajectories q_d(t) with q̇_d(t) and q̈_d(t) (eq 7: twice differentiable): the
interface (:mod:`.base`), the kinds (the paper's eq (54), sinusoids, quintic moves, splines,
a user's function) and the kinds ``isstrack run --trajectory`` offers (:mod:`.registry`)."""

from .base import Trajectory, TrajectorySample, check_joint_limits
from .callable import CallableTrajectory, as_trajectory
from .paper import PaperTrajectory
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
from .spline import SplineTrajectory

__all__ = [
    "CallableTrajectory",
    "PaperTrajectory",
    "QuinticTrajectory",
    "SinusoidTrajectory",
    "SplineTrajectory",
    "Trajectory",
    "TrajectoryKind",
    "TrajectoryOptions",
    "TrajectorySample",
    "as_trajectory",
    "check_joint_limits",
    "register_trajectory_kind",
    "trajectory_kind",
    "trajectory_kinds",
    "unregister_trajectory_kind",
]
