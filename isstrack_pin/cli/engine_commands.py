"""``isstrack check-model``: does a physics engine's model of the robot equal the library's?
And the ``--plant`` option of ``isstrack run``: close the sampled loop through MuJoCo or
PyBullet instead of the library's own model.

Exit codes of check-model: 0 all relative errors ≤ threshold, 1 above it, 2 bad input
(unknown robot, missing extra, a file the engine cannot compile).
"""

from __future__ import annotations

import argparse
import json

from ..exceptions import CLIError
from ..plants.registry import engine_entries, engine_entry
from .checks import positive
from .options import add_robot, command, load_model


def _plant_help() -> str:
    """``--plant``'s help: every registered engine with its summary and extra."""
    listed = [
        f"{e.name} ({e.summary}{f', [{e.extra}] extra' if e.extra else ''})"
        for e in engine_entries()
    ]
    return "what the loop closes through: " + ", ".join(listed) + "; default %(default)s"


def _integrator_help() -> str:
    """``--plant-integrator``'s help: each engine's integrators, its default first."""
    parts = [
        f"{e.name}: {e.integrators[0]} (default)" + "".join(f", {i}" for i in e.integrators[1:])
        if e.integrators
        else f"{e.name} has its own"
        for e in engine_entries()
    ]
    return "; ".join(parts)


def add_plant_options(p: argparse.ArgumentParser) -> None:
    """``--plant``, ``--plant-integrator``, ``--substeps`` (and ``--control-rate`` if the
    parser has none yet) for ``isstrack run``."""
    g = p.add_argument_group("plant of the sampled loop (needs --control-rate)")
    if "--control-rate" not in p._option_string_actions:
        g.add_argument(
            "--control-rate",
            type=positive,
            default=None,
            metavar="HZ",
            help="run the sampled loop at this rate (torque held over each period)",
        )
    engines = engine_entries()  # the registry of isstrack_pin.plants.registry
    g.add_argument(
        "--plant",
        choices=[e.name for e in engines],
        default=engines[0].name,
        help=_plant_help(),
    )
    g.add_argument("--plant-integrator", default=None, help=_integrator_help())
    g.add_argument(
        "--substeps",
        type=int,
        default=None,
        help="plant integration steps per control period (default: 1 for engines, 4 for rk4)",
    )


def make_plant(args: argparse.Namespace, model):
    """The plant ``--plant`` asks for (None: the default ModelPlant of simulate_sampled),
    built by its :mod:`~isstrack_pin.plants.registry` entry.

    Raises:
        CLIError: a plant other than the default (the first engine) or plant options
        without ``--control-rate``; an integrator for an engine that has its own.
        MissingExtraError: the engine's extra is not installed (the message names it).
    """
    default = engine_entries()[0].name
    name = getattr(args, "plant", default)
    rate = getattr(args, "control_rate", None)
    integrator, substeps = args.plant_integrator, args.substeps
    if rate is None:
        if name != default or integrator is not None or substeps is not None:
            raise CLIError(f"--plant {name} needs --control-rate (e.g. --control-rate 1000)")
        return None
    entry = engine_entry(name)
    if integrator is not None and not entry.integrators:
        raise CLIError(f"{entry.label} has one integrator: drop --plant-integrator")
    return entry.build(model, integrator=integrator, substeps=substeps)


def run_sampled(args: argparse.Namespace, controller, plant, **kwargs):
    """``simulate_sampled`` at ``--control-rate`` through ``plant``; its name in the meta."""
    from ..simulation.sample_and_hold import simulate_sampled

    try:
        result = simulate_sampled(controller, rate=args.control_rate, plant=plant, **kwargs)
    finally:
        if plant is not None:
            plant.close()
    label = args.plant if plant is None else f"{args.plant} ({getattr(plant, 'integrator', '')})"
    result.meta.update(plant=label, control_rate=args.control_rate)
    return result


def _setup_check_model(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    engines = engine_entries(checks_model=True)  # those with a model of their own
    extras = ", ".join(f"[{e.extra}]" for e in engines if e.extra)
    p.add_argument(
        "--engine",
        choices=[e.name for e in engines],
        default=engines[0].name,
        help=f"physics engine to compare with (extras {extras}; default %(default)s)",
    )
    p.add_argument(
        "--threshold",
        type=positive,
        default=1e-8,
        help="largest accepted relative error (default %(default)g)",
    )
    p.add_argument(
        "--random",
        type=int,
        default=5,
        metavar="N",
        help="random configurations besides the neutral one (default %(default)s)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the configurations")
    p.add_argument("--json", action="store_true", help="print the report as JSON")


@command(
    "check-model",
    "compare M(q), gravity torque and damping with a physics engine's model (MuJoCo, PyBullet, "
    "...)",
    _setup_check_model,
)
def cmd_check_model(args: argparse.Namespace) -> int:
    from ..plants.model_check import check_model

    model = load_model(args)
    report = check_model(model, args.engine, n_random=args.random, seed=args.seed)
    passed = report.passed(args.threshold)
    if args.json:
        out = report.to_dict()
        out.update(threshold=args.threshold, passed=passed)
        print(json.dumps(out, indent=2))
    else:
        print(
            f"{report.robot} vs {report.engine} ({report.n_configurations} configurations: "
            "neutral + random), worst relative error:"
        )
        for key, err in report.errors.items():
            flag = "ok" if err <= args.threshold else "MISMATCH"
            print(f"  {key:12s} {err:.3e}  {flag}")
        verdict = "agree" if passed else "DO NOT agree"
        print(f"the models {verdict} (threshold {args.threshold:g})")
    return 0 if passed else 1
