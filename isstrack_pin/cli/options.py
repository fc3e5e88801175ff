"""Shared pieces of the ``isstrack`` command line: the subcommand registry, argument types,
option groups (robot, gains, solver, outputs) and output writing.

A new subcommand is one function decorated with :func:`command` that reuses these groups.
"""

from __future__ import annotations

import argparse
import contextlib
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from .._validation import MAX_SAMPLES
from ..exceptions import CLIError, IsstrackError, IsstrackWarning
from .checks import (
    NUMBER_LIST,
    floats,
    in_range,
    non_negative_int,
    positive,
)

__all__ = [
    "add_gains",
    "add_outputs",
    "add_robot",
    "add_solver",
    "command",
    "live_stream",
    "load_model",
    "replay_and_serve",
    "report",
    "say",
    "serve",
    "solver_options",
    "vector",
    "write_all",
]

_COMMANDS: dict[
    str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]
] = {}


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump) and exit code 2; negative numbers and
    lists of them (``--kappas -1,2``, ``--disturbance -1,1``) are values, not options."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NUMBER_LIST

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def command(name: str, help: str, setup: Callable[[argparse.ArgumentParser], None]):
    """Register ``func(args) -> exit code`` as subcommand ``name``."""

    def register(func: Callable[[argparse.Namespace], int]):
        _COMMANDS[name] = (help, setup, func)
        return func

    return register


# -- shared option groups --------------------------------------------------------------
def add_gains(p: argparse.ArgumentParser, kappa: float = 1.0, kappa_note: str = "") -> None:
    g = p.add_argument_group("controller gains (eqs 19, 32; all must be positive)")
    g.add_argument(
        "--kappa",
        type=positive,
        default=kappa,
        help=f"observer gain κ (default %(default)s{kappa_note})",
    )
    g.add_argument("--alpha", type=positive, default=0.1, help="KPES gain α (default %(default)s)")
    g.add_argument("--kp", type=positive, default=6.0, help="K_p = kp·I (default %(default)s)")
    g.add_argument("--kd", type=positive, default=10.0, help="K_d = kd·I (default %(default)s)")


def add_solver(p: argparse.ArgumentParser, t_end: float) -> None:
    g = p.add_argument_group("simulation")
    g.add_argument(
        "--t-end", type=positive, default=t_end, help="final time in s (default %(default)s)"
    )
    g.add_argument(
        "--rtol",
        type=in_range(1e-13, 0.1),
        default=1e-6,
        help="solver relative tolerance, in (1e-13, 0.1] (default %(default)s)",
    )
    g.add_argument(
        "--atol",
        type=in_range(0.0, 1.0),
        default=1e-9,
        help="solver absolute tolerance, in (0, 1] (default %(default)s)",
    )
    g.add_argument(
        "--max-jumps",
        type=non_negative_int,
        metavar="N",
        default=10_000,
        help="stop with an error after this many observer jumps (default %(default)s)",
    )
    g.add_argument(
        "--max-samples",
        type=positive,
        metavar="N",
        default=MAX_SAMPLES,
        help="refuse a run of more samples than this (--t-end × --sample-rate, or × "
        "--control-rate), before it starts (default %(default).0e)",
    )
    g.add_argument(
        "--method",
        choices=("RK45", "DOP853", "LSODA"),
        default="RK45",
        help="solve_ivp method (default %(default)s; LSODA for stiff, heavily damped robots)",
    )
    g.add_argument(
        "--sample-rate",
        type=positive,
        default=100.0,
        help="output samples per second (default %(default)s)",
    )
    g.add_argument(
        "--disturbance",
        type=floats,
        default=None,
        help="constant δ_{p0} entering eq (1) as −δ: d1,d2,... or one value for all joints",
    )


def solver_options(args: argparse.Namespace) -> dict:
    """The keyword arguments of :func:`~isstrack_pin.simulation.continuous.simulate` that
    :func:`add_solver` and ``--quiet`` set."""
    return {
        "rtol": args.rtol,
        "atol": args.atol,
        "method": args.method,
        "sample_rate": args.sample_rate,
        "progress": not getattr(args, "quiet", False),
        "max_jumps": args.max_jumps,
        "max_samples": args.max_samples,
    }


def add_outputs(p: argparse.ArgumentParser, default_out: str) -> None:
    g = p.add_argument_group("outputs")
    g.add_argument(
        "--out", type=Path, default=Path(default_out), help="output folder (default %(default)s)"
    )
    g.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    g.add_argument("--no-html", action="store_true", help="skip the meshcat HTML animation")
    g.add_argument(
        "--fps",
        type=positive,
        default=30.0,
        help="animation frames per second (default %(default)s)",
    )
    g.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no messages")
    g.add_argument(
        "--live",
        action="store_true",
        help="stream the run to a meshcat viewer on 127.0.0.1 while it runs (the URL is "
        "printed), then replay it there",
    )
    g.add_argument(
        "--live-seconds",
        type=positive,
        default=None,
        help="with --live: keep the viewer this long after the run (default: until Ctrl-C)",
    )


def serve(viewer, seconds: float | None) -> None:
    """Keep a live viewer's server up for ``seconds`` (None: until Ctrl-C)."""
    deadline = None if seconds is None else time.monotonic() + seconds
    try:
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass


@contextlib.contextmanager
def live_stream(
    args: argparse.Namespace, model, trajectory, frame: str | None = None
) -> Iterator[Callable | None]:
    """With ``--live``: a LiveViewer on 127.0.0.1 and the ``simulate`` callback streaming to
    it (robot at q, ghost at q_d(t); the paths of ``frame``, default the end effector);
    after the run the result is replayed and served."""
    if not getattr(args, "live", False):
        yield None
        return
    from ..visualization import LiveViewer

    with LiveViewer(model, fps=args.fps, verbose=False, frame=frame) as viewer:
        print(f"meshcat (live): {viewer.url}", flush=True)

        def stream(t: float, q: np.ndarray, jumped: bool) -> None:
            viewer.update(t, q, trajectory.evaluate(t)[0], jump=jumped)

        stream.viewer = viewer  # type: ignore[attr-defined]
        yield stream


def replay_and_serve(args: argparse.Namespace, stream, result) -> None:
    """After a ``--live`` run: replay ``result`` in the live viewer and keep it up."""
    if stream is None:
        return
    stream.viewer.show(result)
    until = "(Ctrl-C to stop)" if args.live_seconds is None else f"for {args.live_seconds:g} s"
    say(args, f"replaying in {stream.viewer.url} {until}")
    serve(stream.viewer, args.live_seconds)


def add_robot(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", help="example-robot-data name (panda, ur5, ...) or a URDF file path")
    p.add_argument(
        "--locked-joint",
        action="append",
        default=None,
        metavar="NAME",
        help="lock a joint at zero (repeatable), in addition to the default locks",
    )
    p.add_argument(
        "--no-default-locks",
        action="store_true",
        help="keep every joint: by default the gripper of known robots, and gripper-like "
        "(finger, gripper, hand, jaw, short prismatic end) and <mimic> joints of other URDFs "
        "are locked at zero",
    )
    p.add_argument(
        "--no-inertial-check",
        action="store_true",
        help="load link masses and inertias no rigid body has (negative mass, inertia "
        "breaking the triangle inequality, inertia without mass) as written; values that "
        "are not finite numbers are refused either way",
    )
    p.add_argument(
        "--package-dir",
        action="append",
        default=None,
        metavar="DIR",
        help="a folder searched for package:// meshes (repeatable)",
    )
    p.add_argument("--gravity", type=float, default=None, help="gravity in m/s² (default 9.81)")
    p.add_argument(
        "--damping",
        type=floats,
        default=None,
        metavar="D[,D...]",
        help="joint damping D0 in N·m·s/rad (or N·s/m): one value for every joint or one per "
        "joint, in place of the URDF's <dynamics damping> (default: the URDF's)",
    )


def load_model(args: argparse.Namespace):
    from ..models import load_robot

    damping = getattr(args, "damping", None)
    if damping is not None and len(damping) == 1:
        damping = damping[0]
    return load_robot(
        args.robot,
        locked_joints=args.locked_joint,
        gravity=args.gravity,
        default_locks=not args.no_default_locks,
        package_dirs=args.package_dir,
        damping=damping,
        check_inertials=not getattr(args, "no_inertial_check", False),
    )


def report(args: argparse.Namespace, result) -> None:
    from ..models import joint_units

    units = set(joint_units(result.meta.get("joint_kinds", ()))[0]) or {"rad"}
    unit = units.pop() if len(units) == 1 else "(rad and m mixed)"
    jumps = f"{result.n_jumps} jump" + ("" if result.n_jumps == 1 else "s")
    say(
        args,
        f"final ‖q_e‖ = {result.qe_norm[-1]:.3g} {unit}, "
        f"W: {result.W[0]:.4g} → {result.W[-1]:.3g}, {jumps}",
    )


def say(args: argparse.Namespace, msg: str) -> None:
    if not getattr(args, "quiet", False):
        print(msg)


def vector(values: list[float] | None, n: int, name: str) -> np.ndarray:
    if values is None:
        return np.zeros(n)
    if len(values) == 1:
        return np.full(n, values[0])
    if len(values) != n:
        raise CLIError(f"--{name} needs 1 or {n} values, got {len(values)}")
    return np.array(values)


def write_all(
    args: argparse.Namespace, result, model, task: tuple[str, np.ndarray] | None = None
) -> dict[str, Path]:
    """CSV, JSON, PNG and HTML of ``result``; ``model`` is the one displayed. An animation
    that cannot be made is a warning: the run's data are written already. ``task`` = (frame,
    ‖x_d − x‖ at each sample) of a task-space reference: the plot adds that error and the
    animation draws that frame's paths (the reference's is the desired path)."""
    from ..studies.paper import write_outputs

    result.meta.setdefault("joint_kinds", list(model.joint_kinds))
    files = write_outputs(result, args.out)
    if not args.no_plots:
        from ..plots.figures import plot_tracking, save_figure

        fig = (
            plot_tracking(result)
            if task is None
            else plot_tracking(result, task_error=task[1], task_frame=task[0])
        )
        files["plot"] = save_figure(fig, args.out / "tracking.png")
    if not args.no_html:
        from ..visualization import export_html

        try:
            files["html"] = export_html(
                result,
                model,
                args.out / "animation.html",
                fps=args.fps,
                frame=None if task is None else task[0],
            )
        except IsstrackError as exc:
            warnings.warn(f"animation.html not written: {exc}", IsstrackWarning, stacklevel=2)
    for kind, path in files.items():
        say(args, f"  {kind:8s} {path} ({_size(Path(path).stat().st_size)})")
    return files


def _size(n_bytes: int) -> str:
    """A file size for people: 812 B, 41.3 kB, 4.1 MB."""
    for unit, scale in (("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.1f} {unit}"
    return f"{n_bytes} B"
