"""``isstrack sweep`` and ``isstrack tune``: many simulations of one scenario in parallel
(local cores or a Dask cluster), and a gain search built on them.

``sweep`` can also vary the controller (``--grid controller=iss,filtered-17,...``, names of
:func:`isstrack_pin.studies.sweeps.scenario.sweep_controllers`); ``tune`` tunes the ISS controller
only."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from collections.abc import Iterator
from pathlib import Path

from ..exceptions import CLIError
from ..studies.sweeps.design import CONTROLLER, PARAMETERS
from ..studies.sweeps.scenario import GAIN_NAMES, SweepScenario, sweep_controllers
from .checks import comma_items, floats, positive, positive_int
from .options import command, say


# -- argument types ----------------------------------------------------------------------
def _name_value(text: str, what: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not value.strip():
        raise argparse.ArgumentTypeError(f"expected NAME={what}, got {text!r}")
    if name not in PARAMETERS:
        raise argparse.ArgumentTypeError(
            f"unknown parameter {name!r} in {text!r}; choose from {', '.join(PARAMETERS)}"
        )
    return name, value


def _gain(text: str, name: str) -> float:
    try:
        val = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{name}: expected a number, got {text!r}") from exc
    if not math.isfinite(val) or val <= 0:
        raise argparse.ArgumentTypeError(f"{name}: gains must be positive, got {text!r}")
    return val


def grid_arg(text: str) -> tuple[str, list]:
    """``NAME=v1,v2,...`` (argparse type); controller names are checked by the library."""
    name, values = _name_value(text, "v1,v2,...")
    if name == CONTROLLER:
        vals: list = comma_items(values)
    else:
        vals = [_gain(v, name) for v in comma_items(values)]
    if not vals:
        raise argparse.ArgumentTypeError(f"{name}: no values in {text!r}")
    return name, vals


def range_arg(text: str) -> tuple[str, tuple]:
    """``NAME=lo:hi`` (argparse type). ``controller`` is passed on as given, for the
    library to refuse (it is not numeric: a grid name only)."""
    name, values = _name_value(text, "lo:hi")
    if name == CONTROLLER:
        return name, (values,)
    lo, sep, hi = values.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=lo:hi, got {text!r}")
    a, b = _gain(lo.strip(), name), _gain(hi.strip(), name)
    if a >= b:
        raise argparse.ArgumentTypeError(f"{name}: the range needs lo < hi, got {text!r}")
    return name, (a, b)


# -- shared options ----------------------------------------------------------------------
def _add_scenario(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario",
        help="'paper' (section 5, the 2-link arm) or a robot name / URDF file as for "
        "`isstrack run` (sinusoid about the neutral configuration)",
    )
    s = p.add_argument_group("scenario")
    s.add_argument(
        "--disturbance",
        type=floats,
        default=None,
        help="constant δ_{p0} entering eq (1) as −δ: d1,d2,... or one value for all joints",
    )
    s.add_argument(
        "--t-end",
        type=positive,
        default=None,
        help="final time in s (default 20 for paper, 10 for robots)",
    )
    s.add_argument("--rtol", type=positive, default=1e-6, help="solver rtol (%(default)s)")
    s.add_argument("--atol", type=positive, default=1e-9, help="solver atol (%(default)s)")
    s.add_argument(
        "--method",
        choices=("RK45", "DOP853", "LSODA"),
        default="RK45",
        help="solve_ivp method (default %(default)s)",
    )
    s.add_argument(
        "--locked-joint", action="append", default=None, metavar="NAME", help="as for run"
    )
    s.add_argument("--gravity", type=float, default=None, help="gravity in m/s² (robots)")
    r = p.add_argument_group("execution")
    r.add_argument(
        "--workers", type=positive_int, default=None, help="local processes (default: all cores)"
    )
    r.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDR",
        help="run on a Dask cluster, e.g. tcp://10.0.0.5:8786 (needs isstrack_pin[dask])",
    )
    r.add_argument("--seed", type=int, default=0, help="random seed (default %(default)s)")
    r.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no messages")


def _scenario(args: argparse.Namespace) -> SweepScenario:
    t_end = args.t_end if args.t_end is not None else (20.0 if args.scenario == "paper" else 10.0)
    return SweepScenario(
        args.scenario,
        disturbance=tuple(args.disturbance) if args.disturbance is not None else None,
        t_end=t_end,
        locked_joints=tuple(args.locked_joint) if args.locked_joint is not None else None,
        gravity=args.gravity,
        rtol=args.rtol,
        atol=args.atol,
        method=args.method,
    )


def _check_scenario(scenario: SweepScenario) -> None:
    """Fail fast (one line) on a robot that does not load or a disturbance of the wrong
    size, instead of one error row per run."""
    from ..studies.sweeps.scenario import scenario_model

    model = scenario_model(scenario)
    scenario.disturbance_vector(model.nv)


@contextlib.contextmanager
def _resumable(args: argparse.Namespace) -> Iterator[None]:
    """Ctrl-C: one line saying that the finished runs are kept, exit code 130."""
    try:
        yield
    except KeyboardInterrupt:
        print(
            f"isstrack {args.command}: interrupted; the finished runs are in "
            f"{args.out / 'sweep.csv'} — run the same command again to resume",
            file=sys.stderr,
        )
        raise SystemExit(130) from None


# -- sweep -------------------------------------------------------------------------------
def _setup_sweep(p: argparse.ArgumentParser) -> None:
    _add_scenario(p)
    d = p.add_argument_group(
        "design (NAME is one of controller, kappa, alpha, kp, kd; the gains not varied keep "
        "their defaults: κ=1 (paper) or 5, α=0.1, kp=6, kd=10; the controller defaults to "
        "iss. controller is one of " + ", ".join(sweep_controllers()) + ": 'iss' is the proposed "
        "controller with the row's gains, the others are the `isstrack compare` "
        "controllers with that study's tuning, which ignore kappa, alpha, kp, kd (the row "
        "still records them; final_W is nan and jumps 0 for the baselines). A controller "
        "column is written only when --grid controller or --controller is given)"
    )
    d.add_argument(
        "--grid",
        type=grid_arg,
        action="append",
        default=[],
        metavar="NAME=v1,v2,...",
        help="values of one gain or controller names (repeatable: cartesian product)",
    )
    d.add_argument("--random", type=positive_int, default=None, metavar="N", help="N random points")
    d.add_argument(
        "--range",
        type=range_arg,
        action="append",
        default=[],
        metavar="NAME=lo:hi",
        help="range of one gain for --random (repeatable): log-uniform if hi/lo ≥ 10, "
        "uniform otherwise (gains only, not controller)",
    )
    for name in GAIN_NAMES:
        d.add_argument(f"--{name}", type=positive, default=None, help=f"fixed {name}")
    d.add_argument(
        "--controller", default=None, metavar="NAME", help="fixed controller (default iss)"
    )
    p.add_argument("--out", type=Path, required=True, help="output folder (sweep.csv, .json)")


def _pairs(items: list, option: str) -> dict:
    out: dict = {}
    for name, value in items:
        if name in out:
            raise CLIError(f"{option} {name} given twice")
        out[name] = value
    return out


@command("sweep", "simulate a grid or random sample of gains in parallel (sweep.csv)", _setup_sweep)
def cmd_sweep(args: argparse.Namespace) -> int:
    from ..studies.sweeps.run import run_sweep

    grid, ranges = _pairs(args.grid, "--grid"), _pairs(args.range, "--range")
    if args.random is not None and not ranges:
        raise CLIError("--random needs at least one --range NAME=lo:hi")
    if ranges and args.random is None:
        raise CLIError("--range needs --random N")
    fixed = {k: getattr(args, k) for k in PARAMETERS if getattr(args, k) is not None}
    for k in fixed:
        if k in grid or k in ranges:
            raise CLIError(f"--{k} is fixed but also varied by --grid/--range")
    scenario = _scenario(args)
    _check_scenario(scenario)
    with _resumable(args):
        res = run_sweep(
            scenario,
            grid=grid,
            random=args.random,
            ranges=ranges,
            base=fixed,
            seed=args.seed,
            workers=args.workers,
            scheduler=args.scheduler,
            out=args.out,
            progress=not args.quiet,
        )
    if res.lost:
        print(
            f"isstrack sweep: {len(res.lost)} runs lost their worker (see the error column); "
            "run the same command again to retry them",
            file=sys.stderr,
        )
    ok = [r for r in res.rows if not r["error"]]
    say(
        args,
        f"{len(res.rows)} runs ({res.computed} simulated, {res.reused} from an earlier sweep, "
        f"{len(res.failed)} failed) → {res.path}",
    )
    if ok:
        best = min(ok, key=lambda r: r["final_qe_norm"])
        gains = ", ".join(f"{k} = {best[k]:.4g}" for k in GAIN_NAMES)
        if CONTROLLER in best:
            gains = f"controller {best[CONTROLLER]}, {gains}"
        say(args, f"smallest final ‖q_e‖ = {best['final_qe_norm']:.3g} rad at {gains}")
    return 1 if res.lost else 0


# -- tune --------------------------------------------------------------------------------
def _setup_tune(p: argparse.ArgumentParser) -> None:
    _add_scenario(p)
    t = p.add_argument_group(
        "search (of the ISS controller's gains; objective: max ‖q_e‖ over the last 20% of "
        "the run; runs with peak |u_i| > cap are infeasible)"
    )
    t.add_argument(
        "--cap-u",
        type=positive,
        default=None,
        help="cap on peak |u_i| (default: the peak of the default gains' run)",
    )
    t.add_argument(
        "--random", type=positive_int, default=24, help="stage-1 random points (%(default)s)"
    )
    t.add_argument("--rounds", type=int, default=3, help="refinement rounds (%(default)s)")
    t.add_argument("--batch", type=positive_int, default=8, help="points per round (%(default)s)")
    t.add_argument(
        "--range",
        type=range_arg,
        action="append",
        default=[],
        metavar="NAME=lo:hi",
        help="search range of one gain (default kappa 0.2:20, alpha 0.02:1, kp and kd 1:100)",
    )
    p.add_argument(
        "--out", type=Path, default=Path("isstrack-tune"), help="output folder (%(default)s)"
    )


@command("tune", "search gains minimising the steady ‖q_e‖ under a disturbance", _setup_tune)
def cmd_tune(args: argparse.Namespace) -> int:
    from ..studies.tuning import tune

    if args.rounds < 0:
        raise CLIError("--rounds must be a non-negative integer")
    scenario = _scenario(args)
    _check_scenario(scenario)
    with _resumable(args):
        res = tune(
            scenario,
            cap_u=args.cap_u,
            bounds=_pairs(args.range, "--range"),
            n_random=args.random,
            rounds=args.rounds,
            batch=args.batch,
            seed=args.seed,
            workers=args.workers,
            scheduler=args.scheduler,
            out=args.out,
            progress=not args.quiet,
        )
    if args.out is not None:
        from ..plots.tuning import plot_tuning

        res.files["plot"] = plot_tuning(res, args.out / "tune.png")
    fmt = ", ".join(f"{k} = {res.best[k]:.4g}" for k in GAIN_NAMES)
    say(args, f"best: {fmt}")
    say(
        args,
        f"objective max ‖q_e‖ over the last 20%: {res.best_objective:.4g} rad "
        f"(defaults: {res.baseline_objective:.4g}), peak |u| ≤ {res.cap_u:g}",
    )
    gx, gy = res.most_influential
    say(
        args,
        f"most influential (|Spearman ρ|): {gx} {res.influence[gx]:.2f}, "
        f"{gy} {res.influence[gy]:.2f}",
    )
    for kind, path in res.files.items():
        say(args, f"  {kind:8s} {path}")
    if not math.isfinite(res.best_objective):
        raise CLIError(f"no run was feasible with peak |u| ≤ {res.cap_u:g}: raise --cap-u")
    return 0
