"""``isstrack inspect`` and ``view``: look at a robot model and replay a saved result."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..exceptions import CLIError
from ..models import joint_units
from .checks import positive
from .options import add_robot, command, load_model, serve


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
    p.add_argument(
        "--control-rate",
        type=positive,
        default=None,
        help="print what limits the sampled loop at HZ (the default gains α = 0.1, K_p = 6, "
        "K_d = 10; the largest safe κ of Heun's scheme)",
    )


@command(
    "inspect",
    "DOF, joints, masses, damping, conversions and mass-matrix bounds of a robot",
    _setup_inspect,
)
def cmd_inspect(args: argparse.Namespace) -> int:
    if args.samples < 1:
        raise CLIError("--samples must be at least 1")
    model = load_model(args)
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
    units, force_units = joint_units(model.joint_kinds)
    for i, name in enumerate(model.joint_names):
        jid = pm.getJointId(name)
        joints.append(
            {
                "name": name,
                "type": pm.joints[jid].shortname().replace("JointModel", ""),
                "kind": model.joint_kinds[i],
                "unit": units[i],
                "force_unit": force_units[i],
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
        "urdf": model.info.urdf_path,
        "dof": model.nv,
        "joints": joints,
        "total_mass": float(sum(pm.inertias[i].mass for i in range(pm.njoints))),
        "gravity": model.gravity,
        "locked_joints": list(model.info.locked_joints),
        "default_locked_joints": list(model.info.default_locked_joints),
        "continuous_joints_converted": list(model.info.converted_joints),
        "mass_matrix_eigenvalues": {
            "samples": args.samples,
            "min": float(eig[:, 0].min()),
            "max": float(eig[:, 1].max()),
        },
    }
    info["mass_matrix_eigenvalues"]["condition"] = float(eig[:, 1].max() / eig[:, 0].min())
    if args.control_rate is not None:
        from ..control.gains import TrackingGains
        from ..control.stiffness import (
            STIFFNESS_THRESHOLD,
            damping_rate,
            max_stable_kappa,
            min_control_rate,
        )

        info["control_rate"] = args.control_rate
        gains = TrackingGains.create(model.nv, 0.1, 6.0, 10.0, 1.0)  # the controller's defaults
        rate, term = min_control_rate(model, gains, seed=args.seed)
        info["min_control_rate_hz"], info["min_control_rate_term"] = rate, term
        info["max_stable_kappa"] = max_stable_kappa(model, args.control_rate, seed=args.seed)
        info["damping_rate_hz"] = damping_rate(model, seed=args.seed)
        info["stiffness_threshold"] = STIFFNESS_THRESHOLD
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    urdf = f" ({info['urdf']})" if info["urdf"] and info["urdf"] != info["source"] else ""
    print(
        f"{info['source']}{urdf}\n  {model.nv} DOF, total mass {info['total_mass']:.3f} kg, "
        f"gravity {model.gravity:g} m/s²"
    )
    by_default = info["default_locked_joints"]
    if by_default and by_default == info["locked_joints"]:
        locked = f"{', '.join(by_default)} (by default)"
    elif by_default:
        locked = f"{', '.join(info['locked_joints'])} (by default: {', '.join(by_default)})"
    else:
        locked = ", ".join(info["locked_joints"]) or "none"
    print(
        f"  locked: {locked}; "
        f"continuous → revolute: {', '.join(info['continuous_joints_converted']) or 'none'}"
    )
    print(
        f"  {'joint':28s} {'type':18s} {'unit':4s} {'lower':>9s} {'upper':>9s} "
        f"{'damping':>8s} {'mass':>8s}"
    )
    for j in joints:
        lower = "-inf" if j["lower"] is None else f"{j['lower']:.3f}"
        upper = "inf" if j["upper"] is None else f"{j['upper']:.3f}"
        print(
            f"  {j['name']:28s} {j['type']:18s} {j['unit']:4s} {lower:>9s} {upper:>9s} "
            f"{j['damping']:8.3g} {j['child_mass']:8.3f}"
        )
    e = info["mass_matrix_eigenvalues"]
    print(
        f"  M(q) eigenvalues over {e['samples']} random q: "
        f"m̲ ≈ {e['min']:.4g}, m̄ ≈ {e['max']:.4g} (eq 2), cond(M) ≤ {e['condition']:.3g}"
    )
    if args.control_rate is not None:
        words = {"K_d": "K_d", "alpha_K_p": "α·K_p", "K_p": "K_p"}
        ok = "enough" if info["min_control_rate_hz"] <= args.control_rate else "too slow"
        print(
            f"  at {args.control_rate:g} Hz ({ok}): the default (exponential) step is stable for "
            "every κ and damping; the default tracking gains need "
            f"≥ {info['min_control_rate_hz']:.3g} Hz, set by "
            f"{words[info['min_control_rate_term']]}"
        )
        print(
            f"  with sampled_scheme='heun': largest safe κ ≈ {info['max_stable_kappa']:.3g} "
            f"(h·(φλ_max(T) + λ_max(D)) ≤ {STIFFNESS_THRESHOLD:g} at rest)"
        )
        if info["damping_rate_hz"] >= args.control_rate:
            print(
                f"  with sampled_scheme='heun' the joint damping alone needs more than "
                f"{info['damping_rate_hz']:.3g} Hz (h·λ_max(D) ≤ 1): no κ is safe at this "
                "rate; raise it, or load the model with a smaller damping (--damping)"
            )
    return 0


# -- view --------------------------------------------------------------------------------
def _setup_view(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "folder", type=Path, help="a folder written by `isstrack paper` or `isstrack run`"
    )
    p.add_argument(
        "--seconds",
        type=positive,
        default=None,
        help="keep the server for this many seconds (> 0), then exit (default: until Ctrl-C)",
    )
    p.add_argument(
        "--package-dir",
        action="append",
        default=None,
        metavar="DIR",
        help="a folder searched for package:// meshes (repeatable; added to the run's own)",
    )
    p.add_argument(
        "--fps",
        type=positive,
        default=30.0,
        help="animation frames per second (default %(default)s)",
    )


def _existing(folders) -> list[str]:
    """The saved --package-dir folders that still exist."""
    return [f for f in folders or () if Path(f).is_dir()]


@command("view", "replay a saved result live in the browser (meshcat on 127.0.0.1)", _setup_view)
def cmd_view(args: argparse.Namespace) -> int:
    from ..models import RobotModel, load_robot, reparametrize
    from ..simulation.result import SimulationResult
    from ..visualization import LiveViewer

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
    model: RobotModel = load_robot(  # exactly the run's locks: they include its defaults
        source,
        locked_joints=summary.get("locked_joints"),
        gravity=summary.get("gravity"),
        default_locks=False,
        package_dirs=[*(args.package_dir or ()), *_existing(summary.get("package_dirs"))],
        check_inertials=False,  # only drawn; the run that saved it checked it (or was told not to)
    )
    if summary.get("reparametrize"):
        model = reparametrize(model, summary["reparametrize"])
    result = SimulationResult.from_csv(csv_path, meta=summary)
    with LiveViewer(model, fps=args.fps, verbose=False) as viewer:
        viewer.show(result)
        until = "  (Ctrl-C to stop)" if args.seconds is None else f"  (for {args.seconds:g} s)"
        print(f"meshcat: {viewer.url}{until}", flush=True)
        serve(viewer, args.seconds)
    return 0
