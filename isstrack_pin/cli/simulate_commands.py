"""``isstrack paper``, ``run`` and ``figure``: simulate and write CSV, JSON, PNG and HTML."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..control.sampled_step import DEFAULT_SCHEME, SCHEMES
from ..exceptions import SimulationInterrupted
from .checks import check_out_dir, positive_floats, preflight_html
from .engine_commands import add_plant_options, make_plant, run_sampled
from .messages import save_partial
from .options import (
    CLIError,
    add_gains,
    add_outputs,
    add_robot,
    add_solver,
    command,
    floats,
    live_stream,
    load_model,
    positive,
    replay_and_serve,
    report,
    say,
    solver_options,
    vector,
    write_all,
)
from .reference_options import (
    add_reference_options,
    build_reference,
    slowing_line,
    task_error_norms,
    warn_if_untrackable,
)

#: Why ``paper`` and ``run`` have different default κ (shown in their --help).
_PAPER_KAPPA_NOTE = (
    ": the paper's section 5.2 uses κ = 1; `isstrack run` defaults to 5 for faster observer "
    "convergence on real arms"
)
_RUN_KAPPA_NOTE = (
    ": faster observer convergence on real arms than the κ = 1 of the paper's section 5.2, "
    "which `isstrack paper` uses"
)


# -- paper -------------------------------------------------------------------------------
def _setup_paper(p: argparse.ArgumentParser) -> None:
    add_gains(p, kappa=1.0, kappa_note=_PAPER_KAPPA_NOTE)
    add_solver(p, t_end=20.0)
    p.add_argument(
        "--model",
        choices=("urdf", "closed_form"),
        default="urdf",
        help="URDF arm through Pinocchio, or the closed form (51)-(53) (the animation shows "
        "the URDF arm: the same system)",
    )
    add_outputs(p, "isstrack-paper")


@command(
    "paper", "the paper's section-5 scenario on the 2-link arm (CSV, JSON, PNG, HTML)", _setup_paper
)
def cmd_paper(args: argparse.Namespace) -> int:
    from ..models import PAPER_P
    from ..studies.paper import paper_model, run_paper
    from ..trajectories import PaperTrajectory

    model = paper_model(args.model)
    display = model if args.model == "urdf" else paper_model("urdf")  # same system, θ coords
    delta = vector(args.disturbance, 2, "disturbance")
    check_out_dir(args.out)
    preflight_html(args, display)
    say(
        args,
        f"simulating the 2-link arm: κ = {args.kappa:g}, δ = {delta.tolist()}, "
        f"t ∈ [0, {args.t_end:g}] s",
    )
    gains = {"alpha": args.alpha, "K_p": args.kp, "K_d": args.kd}
    meta = {  # what a partial run (Ctrl-C) records; a complete one gets run_paper's meta too
        "title": f"2-link arm, κ = {args.kappa:g}, δ = {delta.tolist()}",
        "robot": f"two_link_vertical ({args.model})",
        "robot_source": "two_link_vertical",
        "reparametrize": [list(r) for r in PAPER_P],
        "gravity": 9.8,
        "gains": dict(gains, kappa=args.kappa),
        "disturbance": delta.tolist(),
    }
    with live_stream(args, display, PaperTrajectory()) as stream:
        try:
            result = run_paper(
                args.kappa,
                delta,
                t_end=args.t_end,
                model=model,
                gains=gains,
                callback=stream,
                **solver_options(args),
            )
        except SimulationInterrupted as exc:
            save_partial(args, exc, meta, model)
            raise
        result.meta.update(
            robot_source=meta["robot_source"],
            reparametrize=meta["reparametrize"],
            gravity=meta["gravity"],
        )
        write_all(args, result, display)
        report(args, result)
        replay_and_serve(args, stream, result)
    return 0


# -- run ---------------------------------------------------------------------------------
def _setup_run(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    add_reference_options(p)  # --trajectory and what its kinds read (reference_options.py)
    t = p.add_argument_group("initial state")
    t.add_argument(
        "--q0-offset",
        type=float,
        default=0.1,
        help="initial q = q_d(0) + offset (off the trajectory; default %(default)s rad or m)",
    )
    add_gains(p, kappa=5.0, kappa_note=_RUN_KAPPA_NOTE)
    add_solver(p, t_end=10.0)
    p.add_argument(
        "--noise", type=float, default=0.0, help="measurement-noise std on q in rad (default 0)"
    )
    p.add_argument("--noise-seed", type=int, default=0, help="noise seed (default %(default)s)")
    _add_sampled_loop(p)
    add_outputs(p, "isstrack-run")
    add_plant_options(p)  # --plant (engine_commands.py)


def _add_sampled_loop(p: argparse.ArgumentParser) -> None:
    """Measurement and actuator options of the sampled loop (issue 10; ``--control-rate``,
    ``--plant`` and ``--plant-integrator`` come from :func:`add_plant_options`)."""
    g = p.add_argument_group("sampled loop (with --control-rate; --noise is then per sample)")
    g.add_argument("--encoder-counts", type=int, default=None, help="encoder counts per rev")
    g.add_argument("--delay", type=int, default=0, help="measurement delay in samples")
    g.add_argument(
        "--compensate-delay", action="store_true", help="tell the controller about --delay"
    )
    g.add_argument("--torque-limits", default=None, help="'urdf' or comma-separated |u| limits")
    g.add_argument(
        "--sampled-scheme",
        choices=SCHEMES,
        default=None,
        help="how each sample advances the observer and holds the torque: exponential "
        "(default; stable at every κ and damping) or heun (stable while "
        "h·(φλ_max(T) + λ_max(D)) < 2)",
    )


def _check_sampled_only(args: argparse.Namespace) -> None:
    """The options of :func:`_add_sampled_loop` act in the sampled loop only: an error
    without ``--control-rate`` instead of a run that ignores them."""
    given = [
        option
        for option, value in (
            ("--torque-limits", args.torque_limits is not None),
            ("--encoder-counts", args.encoder_counts is not None),
            ("--delay", args.delay != 0),
            ("--compensate-delay", args.compensate_delay),
            ("--sampled-scheme", args.sampled_scheme is not None),
        )
        if value
    ]
    if given and args.control_rate is None:
        raise CLIError(f"{' and '.join(given)} need --control-rate (e.g. --control-rate 1000)")


def _sampled_options(args: argparse.Namespace, ctrl, model) -> dict:
    """simulate_sampled keywords of :func:`_add_sampled_loop`; the controller gets the same
    torque limits (its observer integrates the clipped torque) and, with
    ``--compensate-delay``, the delay."""
    from ..control.torque_limits import controller_torque_limits

    limits = args.torque_limits
    if limits is not None and limits != "urdf":
        try:
            limits = floats(limits)
        except argparse.ArgumentTypeError as exc:
            raise CLIError(f"--torque-limits: {exc}") from exc
    ctrl.torque_limits = controller_torque_limits(model, limits)
    if args.compensate_delay:
        ctrl.measurement_delay = args.delay
    return {
        "encoder_counts": args.encoder_counts,
        "delay": args.delay,
        "torque_limits": limits,
        "max_samples": args.max_samples,
    }


@command("run", "track a reference on any robot name or URDF (CSV, JSON, PNG, HTML)", _setup_run)
def cmd_run(args: argparse.Namespace) -> int:
    from ..control.iss_controller import ISSTrackingController
    from ..simulation.continuous import simulate
    from ..simulation.noise import MeasurementNoise

    model = load_model(args)
    n = model.nv
    reference = build_reference(args, model)
    traj = reference.trajectory
    if args.noise < 0 or not np.isfinite(args.noise):
        raise CLIError("--noise must be a non-negative number")
    ctrl = ISSTrackingController(
        model,
        traj,
        alpha=args.alpha,
        K_p=args.kp,
        K_d=args.kd,
        kappa=args.kappa,
        sampled_scheme=args.sampled_scheme or DEFAULT_SCHEME,
    )
    noise = (
        MeasurementNoise(args.noise, n, (0.0, args.t_end), seed=args.noise_seed)
        if args.noise > 0
        else None
    )
    q0 = traj.evaluate(0.0)[0] + args.q0_offset
    disturbance = vector(args.disturbance, n, "disturbance")
    _check_sampled_only(args)
    check_out_dir(args.out)
    preflight_html(args, model)
    warn_if_untrackable(args, model, reference)
    say(
        args,
        f"simulating {model.info.source} ({n} DOF{_kinds_note(model)}): {args.trajectory} "
        f"reference, κ = {args.kappa:g}, t ∈ [0, {args.t_end:g}] s",
    )
    slowed = slowing_line(reference, args.t_end)
    if slowed is not None:
        say(args, slowed)
    meta = {
        "title": f"{Path(args.robot).stem if args.robot.endswith('.urdf') else args.robot}: "
        f"κ = {args.kappa:g}",
        "robot": model.info.source,
        "robot_source": model.info.source,  # a name, or the absolute URDF path
        "locked_joints": list(model.info.locked_joints),
        "package_dirs": [str(Path(d).resolve()) for d in args.package_dir or ()],
        "gravity": model.gravity,
        "gains": {"alpha": args.alpha, "K_p": args.kp, "K_d": args.kd, "kappa": args.kappa},
        "disturbance": disturbance.tolist(),
        "joint_kinds": list(model.joint_kinds),
        "sampled_scheme": (args.sampled_scheme or DEFAULT_SCHEME) if args.control_rate else None,
    }
    plant = make_plant(args, model)  # --plant/--control-rate (engine_commands.py)
    with live_stream(args, model, traj, frame=reference.frame) as stream:
        try:
            if args.control_rate is not None:  # the sampled loop, through --plant
                result = run_sampled(
                    args,
                    ctrl,
                    plant,
                    q0=q0,
                    p0=np.zeros(n),
                    t_span=(0.0, args.t_end),
                    disturbance=disturbance,
                    noise_std=args.noise if args.noise > 0 else None,
                    seed=args.noise_seed,
                    callback=stream,
                    progress=not args.quiet,
                    **_sampled_options(args, ctrl, model),
                )
            else:
                result = simulate(
                    ctrl,
                    q0=q0,
                    p0=np.zeros(n),
                    t_span=(0.0, args.t_end),
                    disturbance=disturbance,
                    noise=noise,
                    callback=stream,
                    **solver_options(args),
                )
        except SimulationInterrupted as exc:
            save_partial(args, exc, meta, model)
            raise
        result.meta.update(meta)
        task = None
        e_x = task_error_norms(reference, result.t, result.q)
        if reference.frame is not None and e_x is not None:
            steady = e_x[result.t >= 0.8 * result.t[-1]]
            result.meta.update(task_frame=reference.frame, task_error_steady=float(steady.max()))
            task = (reference.frame, e_x)
        write_all(args, result, model, task=task)
        report(args, result)
        if task is not None:
            say(
                args,
                f"task-space error of {task[0]}: {task[1][0]:.3g} m at t = 0, "
                f"{result.meta['task_error_steady']:.3g} m at most over the last 20 %",
            )
        replay_and_serve(args, stream, result)
    return 0


def _kinds_note(model) -> str:
    n_prismatic = list(model.joint_kinds).count("prismatic")
    return f", {n_prismatic} prismatic: m and N" if n_prismatic else ""


# -- figure ------------------------------------------------------------------------------
def _setup_figure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "number",
        type=int,
        choices=(1, 5, 6, 7),
        help="1: dissipation-rate map; 5: κ study, δ = 0; 6: κ study, δ = [1, 1]; "
        "7: comparison of section 5.4 (t from 0.01 s to 10 s unless --t-end)",
    )
    p.add_argument(
        "--kappas",
        type=positive_floats("κ"),
        default=[1.0, 5.0, 10.0],
        help="positive κ values for figures 5 and 6 (default 1,5,10)",
    )
    p.add_argument(
        "--t-end", type=positive, default=None, help="final time in s (default 20; 7: 10)"
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("isstrack-figures"),
        help="output folder (default %(default)s)",
    )
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no messages")


@command("figure", "reproduce the paper's Figure 1, 5, 6 or 7 as a PNG", _setup_figure)
def cmd_figure(args: argparse.Namespace) -> int:
    from ..plots.figures import plot_dissipation_map, plot_kappa_study, save_figure
    from ..studies.paper import FIGURE1_POINT, figure1_data, figure1_rate, run_paper

    check_out_dir(args.out)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.number == 1:
        alphas, kps, rate = figure1_data()
        fig = plot_dissipation_map(
            alphas,
            kps,
            rate,
            K_d=FIGURE1_POINT["K_d"],
            marker=(FIGURE1_POINT["alpha"], FIGURE1_POINT["K_p"], figure1_rate()),
        )
        path = save_figure(fig, args.out / "figure1.png")
        say(args, f"rate at α = 0.1, K_p = 6, K_d = 10: {figure1_rate():.4f}")
    elif args.number == 7:
        from ..plots.comparison import plot_figure7
        from ..studies.comparison import paper_scenario, run_comparison

        study = run_comparison(paper_scenario(t_end=args.t_end or 10.0), out_dir=args.out)
        path = plot_figure7(study, args.out / "figure7.png")
    else:
        delta = (0.0, 0.0) if args.number == 5 else (1.0, 1.0)
        results = {}
        for k in args.kappas:
            say(args, f"κ = {k:g} ...")
            results[k] = run_paper(k, delta, t_end=args.t_end or 20.0, progress=not args.quiet)
        title = "Figure 5: no disturbance" if args.number == 5 else "Figure 6: δ = [1, 1]"
        path = save_figure(
            plot_kappa_study(results, title=title), args.out / f"figure{args.number}.png"
        )
    say(args, f"  figure   {path}")
    return 0
