"""The ``isstrack`` command line: ``paper``, ``run``, ``figure``, ``inspect``, ``view``.

Subcommands register themselves with :func:`command`; shared option groups (gains, solver,
outputs) are added by the helpers below, so a new subcommand (comparison study, sweeps)
is one decorated function. Errors print one line and exit with code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .exceptions import IsstrackError

__all__ = ["main"]

_COMMANDS: dict[
    str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]
] = {}


class CLIError(IsstrackError):
    """A bad command-line value."""


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump) and exit code 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def command(name: str, help: str, setup: Callable[[argparse.ArgumentParser], None]):
    """Register ``func(args) -> exit code`` as subcommand ``name``."""

    def register(func: Callable[[argparse.Namespace], int]):
        _COMMANDS[name] = (help, setup, func)
        return func

    return register


# -- shared option groups --------------------------------------------------------------
def floats(text: str) -> list[float]:
    """Parse ``"1,2.5,-3"`` (argparse type)."""
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc
    if not vals or not all(np.isfinite(vals)):
        raise argparse.ArgumentTypeError(f"expected finite comma-separated numbers, got {text!r}")
    return vals


def positive(text: str) -> float:
    try:
        val = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from exc
    if not np.isfinite(val) or val <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return val


def add_gains(p: argparse.ArgumentParser, kappa: float = 1.0) -> None:
    g = p.add_argument_group("controller gains (eqs 19, 32; all must be positive)")
    g.add_argument(
        "--kappa", type=positive, default=kappa, help="observer gain κ (default %(default)s)"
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
        type=positive,
        default=1e-6,
        help="solver relative tolerance (default %(default)s)",
    )
    g.add_argument(
        "--atol",
        type=positive,
        default=1e-9,
        help="solver absolute tolerance (default %(default)s)",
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


def add_robot(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", help="example-robot-data name (panda, ur5, ...) or a URDF file path")
    p.add_argument(
        "--locked-joint",
        action="append",
        default=None,
        metavar="NAME",
        help="lock a joint at zero (repeatable); default: the gripper of known robots",
    )
    p.add_argument("--gravity", type=float, default=None, help="gravity in m/s² (default 9.81)")


def _load(args: argparse.Namespace):
    from .models import load_robot

    return load_robot(args.robot, locked_joints=args.locked_joint, gravity=args.gravity)


def _report(args: argparse.Namespace, result) -> None:
    _say(
        args,
        f"final ‖q_e‖ = {result.qe_norm[-1]:.3g} rad, W: {result.W[0]:.4g} → {result.W[-1]:.3g}, "
        f"{result.n_jumps} jumps",
    )


def _say(args: argparse.Namespace, msg: str) -> None:
    if not getattr(args, "quiet", False):
        print(msg)


def _vector(values: list[float] | None, n: int, name: str) -> np.ndarray:
    if values is None:
        return np.zeros(n)
    if len(values) == 1:
        return np.full(n, values[0])
    if len(values) != n:
        raise CLIError(f"--{name} needs 1 or {n} values, got {len(values)}")
    return np.array(values)


def _write_all(args: argparse.Namespace, result, model) -> dict[str, Path]:
    from .paper import write_outputs

    files = write_outputs(result, args.out)
    if not args.no_plots:
        from .plots import plot_tracking, save_figure

        files["plot"] = save_figure(plot_tracking(result), args.out / "tracking.png")
    if not args.no_html:
        from .visualization import export_html

        files["html"] = export_html(result, model, args.out / "animation.html", fps=args.fps)
    for kind, path in files.items():
        _say(args, f"  {kind:8s} {path}")
    return files


# -- paper -------------------------------------------------------------------------------
def _setup_paper(p: argparse.ArgumentParser) -> None:
    add_gains(p)
    add_solver(p, t_end=20.0)
    p.add_argument(
        "--model",
        choices=("urdf", "closed_form"),
        default="urdf",
        help="URDF arm through Pinocchio, or the closed form (51)-(53)",
    )
    add_outputs(p, "isstrack-paper")


@command(
    "paper", "the paper's section-5 scenario on the 2-link arm (CSV, JSON, PNG, HTML)", _setup_paper
)
def cmd_paper(args: argparse.Namespace) -> int:
    from .models import PAPER_P
    from .paper import paper_model, run_paper

    model = paper_model(args.model)
    delta = _vector(args.disturbance, 2, "disturbance")
    _say(
        args,
        f"simulating the 2-link arm: κ = {args.kappa:g}, δ = {delta.tolist()}, "
        f"t ∈ [0, {args.t_end:g}] s",
    )
    gains = {"alpha": args.alpha, "K_p": args.kp, "K_d": args.kd}
    result = run_paper(
        args.kappa,
        delta,
        t_end=args.t_end,
        model=model,
        gains=gains,
        rtol=args.rtol,
        atol=args.atol,
        method=args.method,
        sample_rate=args.sample_rate,
        progress=not args.quiet,
    )
    result.meta.update(
        robot_source="two_link_vertical",
        reparametrize=[list(r) for r in PAPER_P],
        gravity=9.8,
    )
    _write_all(args, result, model)
    _report(args, result)
    return 0


# -- run ---------------------------------------------------------------------------------
def _setup_run(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    t = p.add_argument_group("reference trajectory")
    t.add_argument(
        "--trajectory",
        choices=("sine", "quintic", "hold"),
        default="sine",
        help="sine: per-joint sinusoids; quintic: rest-to-rest move; "
        "hold: constant (default %(default)s)",
    )
    t.add_argument(
        "--center",
        type=floats,
        default=None,
        help="centre / start configuration (default: middle of the joint limits)",
    )
    t.add_argument(
        "--amplitude", type=float, default=0.3, help="sine amplitude in rad (default %(default)s)"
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
        help="quintic: goal = centre + offset in rad (default %(default)s)",
    )
    t.add_argument(
        "--q0-offset",
        type=float,
        default=0.1,
        help="initial q = q_d(0) + offset (off the trajectory; default %(default)s rad)",
    )
    add_gains(p, kappa=5.0)
    add_solver(p, t_end=10.0)
    p.add_argument(
        "--noise", type=float, default=0.0, help="measurement-noise std on q in rad (default 0)"
    )
    p.add_argument("--noise-seed", type=int, default=0, help="noise seed (default %(default)s)")
    add_outputs(p, "isstrack-run")


@command("run", "track a reference on any robot name or URDF (CSV, JSON, PNG, HTML)", _setup_run)
def cmd_run(args: argparse.Namespace) -> int:
    from .controller import ISSTrackingController
    from .simulation import MeasurementNoise, simulate
    from .trajectories import QuinticTrajectory, SinusoidTrajectory, check_joint_limits

    model = _load(args)
    n = model.nv
    center = model.neutral() if args.center is None else _vector(args.center, n, "center")
    if args.trajectory == "sine":
        traj = SinusoidTrajectory(
            center,
            amplitude=args.amplitude,
            frequency=args.frequency,
            phase=np.linspace(0, np.pi, n),
        )
    elif args.trajectory == "quintic":
        traj = QuinticTrajectory(center, center + args.goal_offset, 0.0, max(args.t_end / 2, 0.5))
    else:
        traj = SinusoidTrajectory(center, amplitude=0.0)
    if args.noise < 0 or not np.isfinite(args.noise):
        raise CLIError("--noise must be a non-negative number")
    check_joint_limits(traj, model, 0.0, args.t_end)
    ctrl = ISSTrackingController(
        model, traj, alpha=args.alpha, K_p=args.kp, K_d=args.kd, kappa=args.kappa
    )
    noise = (
        MeasurementNoise(args.noise, n, (0.0, args.t_end), seed=args.noise_seed)
        if args.noise > 0
        else None
    )
    q0 = traj.evaluate(0.0)[0] + args.q0_offset
    _say(
        args,
        f"simulating {model.info.source} ({n} DOF): {args.trajectory} reference, "
        f"κ = {args.kappa:g}, t ∈ [0, {args.t_end:g}] s",
    )
    result = simulate(
        ctrl,
        q0=q0,
        p0=np.zeros(n),
        t_span=(0.0, args.t_end),
        disturbance=_vector(args.disturbance, n, "disturbance"),
        noise=noise,
        rtol=args.rtol,
        atol=args.atol,
        method=args.method,
        sample_rate=args.sample_rate,
        progress=not args.quiet,
    )
    result.meta.update(
        title=f"{Path(args.robot).stem if args.robot.endswith('.urdf') else args.robot}: "
        f"κ = {args.kappa:g}",
        robot=model.info.source,
        robot_source=args.robot,
        locked_joints=list(model.info.locked_joints),
        gravity=model.gravity,
        gains={"alpha": args.alpha, "K_p": args.kp, "K_d": args.kd, "kappa": args.kappa},
        disturbance=_vector(args.disturbance, n, "disturbance").tolist(),
    )
    _write_all(args, result, model)
    _report(args, result)
    return 0


# -- figure ------------------------------------------------------------------------------
def _setup_figure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "number",
        type=int,
        choices=(1, 5, 6),
        help="1: dissipation-rate map; 5: κ study, δ = 0; 6: κ study, δ = [1, 1]",
    )
    p.add_argument(
        "--kappas",
        type=floats,
        default=[1.0, 5.0, 10.0],
        help="κ values for figures 5 and 6 (default 1,5,10)",
    )
    p.add_argument(
        "--t-end", type=positive, default=20.0, help="final time in s (default %(default)s)"
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("isstrack-figures"),
        help="output folder (default %(default)s)",
    )
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no messages")


@command("figure", "reproduce the paper's Figure 1, 5 or 6 as a PNG", _setup_figure)
def cmd_figure(args: argparse.Namespace) -> int:
    from .paper import FIGURE1_POINT, figure1_data, figure1_rate, run_paper
    from .plots import plot_dissipation_map, plot_kappa_study, save_figure

    args.out.mkdir(parents=True, exist_ok=True)
    if args.number == 1:
        alphas, kps, rate = figure1_data()
        fig = plot_dissipation_map(
            alphas,
            kps,
            rate,
            K_d=FIGURE1_POINT["K_d"],
            marker=(FIGURE1_POINT["alpha"], FIGURE1_POINT["K_p"]),
        )
        path = save_figure(fig, args.out / "figure1.png")
        _say(args, f"rate at α = 0.1, K_p = 6, K_d = 10: {figure1_rate():.4f}")
    else:
        delta = (0.0, 0.0) if args.number == 5 else (1.0, 1.0)
        results = {}
        for k in args.kappas:
            _say(args, f"κ = {k:g} ...")
            results[k] = run_paper(k, delta, t_end=args.t_end, progress=not args.quiet)
        title = "Figure 5: no disturbance" if args.number == 5 else "Figure 6: δ = [1, 1]"
        path = save_figure(
            plot_kappa_study(results, title=title), args.out / f"figure{args.number}.png"
        )
    _say(args, f"  figure   {path}")
    return 0


# -- inspect -----------------------------------------------------------------------------
def _setup_inspect(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    p.add_argument(
        "--samples",
        type=int,
        default=200,
        help="random configurations for the mass-matrix bounds (default %(default)s)",
    )
    p.add_argument(
        "--seed", type=int, default=0, help="seed of the configuration sample (default %(default)s)"
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of text")


@command(
    "inspect",
    "DOF, joints, masses, damping, conversions and mass-matrix bounds of a robot",
    _setup_inspect,
)
def cmd_inspect(args: argparse.Namespace) -> int:
    if args.samples < 1:
        raise CLIError("--samples must be at least 1")
    model = _load(args)
    pm = model.model
    lo, hi = model.position_limits
    rng = np.random.default_rng(args.seed)
    lo_s, hi_s = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    eig = np.array(
        [
            np.linalg.eigvalsh(model.mass_matrix(rng.uniform(lo_s, hi_s)))[[0, -1]]
            for _ in range(args.samples)
        ]
    )
    joints = []
    for i, name in enumerate(model.joint_names):
        jid = pm.getJointId(name)
        joints.append(
            {
                "name": name,
                "type": pm.joints[jid].shortname().replace("JointModel", ""),
                "lower": float(lo[i])
                if np.isfinite(lo[i])
                else None,  # None: unbounded (strict JSON)
                "upper": float(hi[i]) if np.isfinite(hi[i]) else None,
                "damping": float(model.damping_matrix(np.zeros(model.nv))[i, i]),
                "child_mass": float(pm.inertias[jid].mass),
            }
        )
    info = {
        "source": model.info.source,
        "dof": model.nv,
        "joints": joints,
        "total_mass": float(sum(pm.inertias[i].mass for i in range(pm.njoints))),
        "gravity": model.gravity,
        "locked_joints": list(model.info.locked_joints),
        "continuous_joints_converted": list(model.info.converted_joints),
        "mass_matrix_eigenvalues": {
            "samples": args.samples,
            "min": float(eig[:, 0].min()),
            "max": float(eig[:, 1].max()),
        },
    }
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(
        f"{info['source']}\n  {model.nv} DOF, total mass {info['total_mass']:.3f} kg, "
        f"gravity {model.gravity:g} m/s²"
    )
    print(
        f"  locked: {', '.join(info['locked_joints']) or 'none'}; "
        f"continuous → revolute: {', '.join(info['continuous_joints_converted']) or 'none'}"
    )
    print(f"  {'joint':28s} {'type':10s} {'lower':>9s} {'upper':>9s} {'damping':>8s} {'mass':>8s}")
    for j in joints:
        lower = "-inf" if j["lower"] is None else f"{j['lower']:.3f}"
        upper = "inf" if j["upper"] is None else f"{j['upper']:.3f}"
        print(
            f"  {j['name']:28s} {j['type']:10s} {lower:>9s} {upper:>9s} "
            f"{j['damping']:8.3g} {j['child_mass']:8.3f}"
        )
    e = info["mass_matrix_eigenvalues"]
    print(
        f"  M(q) eigenvalues over {e['samples']} random q: "
        f"m̲ ≈ {e['min']:.4g}, m̄ ≈ {e['max']:.4g} (eq 2)"
    )
    return 0


# -- view --------------------------------------------------------------------------------
def _setup_view(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "folder", type=Path, help="a folder written by `isstrack paper` or `isstrack run`"
    )
    p.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="keep the server for this long, then exit (default: until Ctrl-C)",
    )
    p.add_argument(
        "--fps",
        type=positive,
        default=30.0,
        help="animation frames per second (default %(default)s)",
    )


@command("view", "replay a saved result live in the browser (meshcat on 127.0.0.1)", _setup_view)
def cmd_view(args: argparse.Namespace) -> int:
    from .models import load_robot, reparametrize
    from .result import SimulationResult
    from .visualization import LiveViewer

    summary_path, csv_path = args.folder / "summary.json", args.folder / "trajectory.csv"
    if not summary_path.is_file() or not csv_path.is_file():
        raise CLIError(
            f"{args.folder} has no summary.json and trajectory.csv; "
            "run `isstrack paper` or `isstrack run` first"
        )
    try:
        summary = json.loads(summary_path.read_text())
    except json.JSONDecodeError as exc:
        raise CLIError(f"{summary_path} is not valid JSON: {exc}") from exc
    source = summary.get("robot_source")
    if not source:
        raise CLIError(f"{summary_path} does not name its robot (robot_source)")
    model = load_robot(
        source, locked_joints=summary.get("locked_joints"), gravity=summary.get("gravity")
    )
    if summary.get("reparametrize"):
        model = reparametrize(model, summary["reparametrize"])
    result = SimulationResult.from_csv(csv_path, meta=summary)
    with LiveViewer() as viewer:
        viewer.show(result, model, fps=args.fps)
        print(f"meshcat: {viewer.url}  (Ctrl-C to stop)", flush=True)
        try:
            deadline = None if args.seconds is None else time.monotonic() + args.seconds
            while deadline is None or time.monotonic() < deadline:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
    return 0


# -- entry point -------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="isstrack", description="Position-only ISS trajectory tracking for URDF robots."
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"isstrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (help_text, setup, func) in _COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        setup(p)
        p.set_defaults(func=func)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``isstrack``; returns the exit code (2 on bad arguments, files or models)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (IsstrackError, OSError, ValueError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"isstrack {args.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
