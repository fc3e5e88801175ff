"""The reference options of ``isstrack run`` and ``check-reference``: the ``--trajectory``
kinds of :mod:`isstrack_pin.trajectories.registry` and what they read (joint-space centre,
sine, quintic; waypoints and limits; frame, centre point, radius, period, poses, refusing
or slowing near a singularity), the reference built from them, the line saying how much a
slowed path was slowed, and the one warning ``run`` gives when the reference cannot be
tracked."""

from __future__ import annotations

import argparse
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import CLIError, ReferenceWarning
from ..trajectories.base import Trajectory
from ..trajectories.registry import TrajectoryOptions, trajectory_kind, trajectory_kinds
from .checks import floats, positive
from .options import vector

__all__ = [
    "Reference",
    "add_reference_options",
    "build_reference",
    "slowing_line",
    "task_error_norms",
    "warn_if_untrackable",
]


@dataclass
class Reference:
    """The built reference, its kind's name and, for a task-space kind, the task frame."""

    trajectory: Trajectory
    kind: str
    frame: str | None = None


def add_reference_options(p: argparse.ArgumentParser) -> None:
    t = p.add_argument_group("reference trajectory")
    kinds = trajectory_kinds()  # the registry of isstrack_pin.trajectories.registry
    t.add_argument(
        "--trajectory",
        choices=[k.name for k in kinds],
        default=kinds[0].name,
        help="; ".join(f"{k.name}: {k.help}" for k in kinds) + " (default %(default)s)",
    )
    t.add_argument(
        "--center",
        type=floats,
        default=None,
        help="centre / start configuration (default: middle of the joint limits); for line "
        "and circle the centre point x,y,z in m (default: the path starts where --frame is at "
        "the middle of the joint limits)",
    )
    t.add_argument(
        "--amplitude",
        type=float,
        default=0.3,
        help="sine amplitude in rad, m for prismatic joints (default %(default)s)",
    )
    t.add_argument(
        "--frequency",
        type=positive,
        default=0.25,
        help="sine frequency in Hz (default %(default)s)",
    )
    t.add_argument(
        "--goal-offset",
        type=float,
        default=0.5,
        help="quintic: goal = centre + offset in rad or m (default %(default)s)",
    )
    t.add_argument(
        "--waypoints",
        metavar="FILE.csv",
        default=None,
        help="waypoints: one configuration per row (a header row of joint names is optional)",
    )
    t.add_argument(
        "--limits",
        default="urdf",
        help="waypoints: 'urdf' (URDF velocity limits, 5 rad/s², 50 rad/s³), 'urdf,A,J' or "
        "'V,A,J' (default %(default)s)",
    )
    t.add_argument(
        "--frame", default=None, help="line, circle, path: the task frame (default: the last)"
    )
    t.add_argument(
        "--radius",
        type=positive,
        default=0.1,
        help="circle radius, half the line in m (default %(default)s)",
    )
    t.add_argument(
        "--period",
        type=positive,
        default=5.0,
        help="one circle turn or line back-and-forth in s (default %(default)s)",
    )
    t.add_argument(
        "--path", metavar="FILE.csv", default=None, help="path: poses t,x,y,z[,qx,qy,qz,qw]"
    )
    t.add_argument(
        "--near-singularity",
        choices=["refuse", "slow"],
        default=None,
        help="line, circle, path: near a singularity refuse the path (default), or slow it "
        "where a joint velocity would exceed the URDF's limit (the run then covers less of "
        "the path)",
    )


def build_reference(args: argparse.Namespace, model, t_margin: float = 0.5) -> Reference:
    """The reference of ``--trajectory`` for ``model`` over [0, ``--t-end`` + ``t_margin``]."""
    kind = trajectory_kind(args.trajectory)
    n = model.nv
    point = None
    if kind.center == "point":
        center = model.neutral()
        if args.center is not None:
            if len(args.center) != 3:
                raise CLIError(f"--center of --trajectory {kind.name} is a point x,y,z in m")
            point = np.array(args.center, dtype=np.float64)
    else:
        center = model.neutral() if args.center is None else vector(args.center, n, "center")
    for option, value in (("--frame", args.frame), ("--near-singularity", args.near_singularity)):
        if value is not None and kind.center != "point":
            raise CLIError(f"{option} is for the task-space kinds, not --trajectory {kind.name}")
    for option, needed in (("--waypoints", "waypoints"), ("--path", "path")):
        if getattr(args, option[2:]) is not None and args.trajectory != needed:
            raise CLIError(f"{option} is for --trajectory {needed}")
    for option in ("waypoints", "path"):
        value = getattr(args, option)
        if value is not None and not Path(value).is_file():
            raise CLIError(f"--{option} {value}: no such file")
    options = TrajectoryOptions(
        center=center,
        amplitude=args.amplitude,
        frequency=args.frequency,
        goal_offset=args.goal_offset,
        t_end=args.t_end,
        model=model,
        waypoints=args.waypoints,
        limits=args.limits,
        frame=args.frame,
        point=point,
        radius=args.radius,
        period=args.period,
        path=args.path,
        t_margin=t_margin,
        near_singularity=args.near_singularity or "refuse",
    )
    traj = kind.build(options)
    frame = getattr(traj, "frame", None) if kind.center == "point" else None
    return Reference(traj, kind.name, frame)


def slowing_line(reference: Reference, t_end: float, samples: int = 400) -> str | None:
    """With ``--near-singularity slow``: how much the path is slowed over [0, ``t_end``] (its
    least speed ṡ on ``samples`` uniform times, and when) and how far along it the run gets;
    None for a reference that is not a slowed task-space path."""
    traj: Any = reference.trajectory
    if getattr(traj, "slowing", None) is None:
        return None
    times = np.linspace(0.0, min(t_end, traj.t_span[1]), samples)
    speeds = np.array([traj.path_time(float(t))[1] for t in times])
    k = int(np.argmin(speeds))
    if speeds[k] > 0.999:
        return "the path is not slowed: its joint velocities stay within their limits"
    return (
        f"the path is slowed to keep its joint velocities within their limits, down to "
        f"{speeds[k]:.3g} of its speed at t = {times[k]:.3g} s; at t = {times[-1]:g} s it is "
        f"at path time {traj.path_time(float(times[-1]))[0]:.3g} s"
    )


def task_error_norms(reference: Reference, t: np.ndarray, q: np.ndarray) -> np.ndarray | None:
    """‖p_d(t) − p(q)‖ of the task frame at each sample (m), or None for a joint-space kind."""
    task_error = getattr(reference.trajectory, "task_error", None)
    if reference.frame is None or task_error is None:
        return None
    pairs = zip(t, q, strict=True)
    return np.array([np.linalg.norm(task_error(qk, float(tk))[:3]) for tk, qk in pairs])


def warn_if_untrackable(args: argparse.Namespace, model, reference: Reference) -> None:
    """``run``: one warning line if :func:`check_reference` finds a velocity, torque or
    sample-period problem (the first, and how many more; ``isstrack check-reference`` lists
    them). Position limits are left to the simulator's own warning, so each is said once."""
    from ..studies.reference_check import check_reference

    period = None if args.control_rate is None else 1.0 / args.control_rate
    check = check_reference(model, reference.trajectory, (0.0, args.t_end), sample_period=period)
    # position limits: the simulator's TrajectoryLimitWarning says it already
    problems = [p for p in check.problems if p.kind != "position"]
    if not problems:
        return
    more = len(problems) - 1
    also = f" (and {more} more: isstrack check-reference lists them)" if more else ""
    warnings.warn(
        f"the reference may not be trackable: {problems[0].line()}{also}",
        ReferenceWarning,
        stacklevel=2,
    )
