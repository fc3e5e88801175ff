"""``isstrack compare``: the comparison study of section 5.4 (Figure 7) and beyond it."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..exceptions import CLIError
from .checks import comma_items, floats, non_negative, positive
from .options import command, say, vector


def _names(text: str) -> list[str]:
    from ..control.registry import controller_names

    names = comma_items(text)
    known = controller_names()
    bad = [n for n in names if n not in known]
    if not names or bad:
        raise argparse.ArgumentTypeError(
            f"unknown controller {', '.join(bad) or repr(text)}; choose from {', '.join(known)}"
        )
    return names


def _controllers_help() -> str:
    """The ``--controllers`` help: every registered controller with its label."""
    from ..control.registry import controller_entries

    listed = ", ".join(f"{e.name} ({e.label})" for e in controller_entries())
    return f"comma-separated subset of {listed} (default all, in this order)"


def _setup(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "robot",
        nargs="?",
        default=None,
        metavar="ROBOT",
        help="example-robot-data name (panda, ur5, ...) or URDF path; omitted: the paper's "
        "2-link arm of section 5.4 with the paper's gains (t from 0.01 s)",
    )
    p.add_argument(
        "--t-end", type=positive, default=10.0, help="final time in s (default %(default)s)"
    )
    p.add_argument(
        "--disturbance",
        type=floats,
        default=None,
        help="constant δ_{p0} entering eq (1) as −δ (as in `isstrack paper`, `run`): d1,d2,... "
        "or one value for all joints",
    )
    p.add_argument(
        "--noise", type=non_negative, default=0.0, help="std of Gaussian noise on q in rad"
    )
    p.add_argument(
        "--control-rate",
        type=positive,
        default=None,
        metavar="HZ",
        help="run every controller in the sampled loop at HZ with the torque held "
        "(default: continuous time)",
    )
    p.add_argument(
        "--controllers",
        type=_names,
        default=None,
        help=_controllers_help(),
    )
    p.add_argument(
        "--kappas",
        type=floats,
        default=[],
        help="extra runs of the proposed scheme (tuning 1's α, K_p, K_d) with these κ",
    )
    p.add_argument(
        "--model",
        choices=("urdf", "closed_form"),
        default="urdf",
        help="2-link arm only: the URDF through Pinocchio or the closed form (51)-(56)",
    )
    p.add_argument("--seed", type=int, default=0, help="noise seed (default %(default)s)")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("isstrack-compare"),
        help="output folder (default %(default)s)",
    )
    p.add_argument("--quiet", "-q", action="store_true", help="print the summary table only")


def _compile_line(rows: list[dict]) -> str:
    """The warm-up time kept out of the wall column: numba's one-off compile after an install
    (or loading the compiled kernels), per controller where it took 0.1 s or more."""
    total = sum(r["compile_time_s"] for r in rows)
    slow = [f"{r['controller']} {r['compile_time_s']:.3g} s" for r in rows]
    slow = [s for s, r in zip(slow, rows, strict=True) if r["compile_time_s"] >= 0.1]
    where = f" ({', '.join(slow)})" if slow else ""
    return (
        f"compile/load of the compiled kernels before the timed runs, not in 'wall': "
        f"{total:.3g} s{where}"
    )


@command(
    "compare",
    "compare the proposed scheme with the baselines of section 5.4 (CSV, summary, Figure 7)",
    _setup,
)
def cmd_compare(args: argparse.Namespace) -> int:
    from ..studies.comparison import arm_scenario, format_summary, paper_scenario, run_comparison

    if args.robot is None:
        scenario = paper_scenario(args.model, t_end=args.t_end)
    else:
        scenario = arm_scenario(args.robot, t_end=args.t_end)
    if not scenario.t_end > scenario.t0:
        raise CLIError(f"--t-end must exceed the start time {scenario.t0:g} s")
    n = scenario.model.nv
    delta = None if args.disturbance is None else vector(args.disturbance, n, "disturbance")
    if any(k <= 0 for k in args.kappas):
        raise CLIError("--kappas must be positive")
    import importlib.util

    figure = importlib.util.find_spec("matplotlib") is not None
    if not figure:
        say(
            args,
            "matplotlib is not installed: figure7.png skipped (pip install isstrack_pin[plot])",
        )
    say(args, f"comparison: {scenario.description}")
    study = run_comparison(
        scenario,
        controllers=args.controllers,
        disturbance=delta,
        noise_std=args.noise or None,
        control_rate=args.control_rate,
        iss_kappas=args.kappas,
        seed=args.seed,
        out_dir=args.out,
        progress=None if args.quiet else (lambda name: print(f"  running {name} ...", flush=True)),
    )
    if figure:
        from ..plots.comparison import plot_figure7

        study.files["figure7"] = plot_figure7(study, args.out / "figure7.png")
    print(format_summary(study.summary))
    print(_compile_line(study.summary))
    say(args, f"  files    {args.out}/ (summary.csv, figure7.png, <controller>.csv)")
    return 0
