"""``isstrack check-model``: does a physics engine's model of the robot equal the library's?

Exit codes: 0 all relative errors ≤ threshold, 1 above it, 2 bad input (unknown robot,
missing extra, a file the engine cannot compile).
"""

from __future__ import annotations

import argparse
import json

from .options import add_robot, command, load_model, positive


def _setup_check_model(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    p.add_argument(
        "--engine",
        choices=("mujoco", "pybullet"),
        default="mujoco",
        help="physics engine to compare with (extras [mujoco], [pybullet]; default %(default)s)",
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
    "compare M(q), gravity torque and damping with a physics engine's model (MuJoCo, PyBullet)",
    _setup_check_model,
)
def cmd_check_model(args: argparse.Namespace) -> int:
    from ..model_check import check_model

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
