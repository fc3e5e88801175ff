"""The comparison study of section 5.4 (Figure 7) and its extensions beyond the paper.

Every controller runs from the same initial state on the same plant; for each the study
records ‖q − q_d‖, ‖u − u_d‖ (u_d the nominal input of eq 57) and u, and summarises them.

Default scenario (:func:`paper_scenario`): section 5.4 exactly as its authors ran it — the
setup of 5.1 (q(t₀) = (0, 0), p₀(t₀) = (−1, 2), p̂(t₀) = 0, trajectory (54)), t from
t₀ = 0.01 s to 10 s, δ = 0, the paper's gains for every baseline and the two tunings of the
proposed scheme. Options: a constant disturbance δ (entering as −δ, as in
:func:`~isstrack_pin.simulation.continuous.simulate`), Gaussian noise on the measured q, a
sampled loop at a given rate with the torque held (each controller's ``step``, via
:func:`~isstrack_pin.simulation.sample_and_hold.simulate_sampled`), and any arm
(:func:`arm_scenario`: a sinusoid about a bent configuration, every joint 0.2 rad off at the
start, the baselines' inertia-scaled defaults).

The controllers, their labels, citations and study tunings are the entries of
:mod:`isstrack_pin.control.registry` (a registered controller joins the study), plus runs of
the proposed scheme with tuning 1's α, K_p, K_d and another κ (``iss-kappa-<κ>``).

Integration (continuous time): scipy's RK45 with rtol = atol = 10⁻⁶, the tolerances of the
authors' MATLAB ode45 runs (AbsTol left at its default 10⁻⁶), except a controller whose entry
asks for a fixed step (the sliding mode [19], whose law is discontinuous): fixed-step RK4
(:mod:`isstrack_pin.simulation.fixed_step`).

Timing: each run is preceded by an untimed copy over its first :data:`WARM_UP_SPAN` s, so
that the wall time of a run (``wall_time_s``) is its simulation alone; the warm-up's time is
``compile_time_s`` (numba compiles the kernels once after an install, about 35 s in all, and
loads them from the disk cache in later processes).
"""

from __future__ import annotations

import csv
import dataclasses
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector, as_vector
from ..control.interface import PositionFeedbackController
from ..control.registry import ControllerEntry, controller_entry, controller_names
from ..exceptions import ConfigurationError
from ..models.base import RobotModel
from ..simulation.result import SimulationResult
from ..trajectories import PaperTrajectory, SinusoidTrajectory, Trajectory

__all__ = [
    "BENT_CONFIGURATIONS",
    "KAPPA_RUN_PREFIX",
    "KAPPA_RUN_TUNING",
    "SUMMARY_COLUMNS",
    "ComparisonScenario",
    "ComparisonStudy",
    "ControllerRun",
    "arm_scenario",
    "build_controller",
    "fixed_step_of",
    "format_summary",
    "paper_scenario",
    "record_times",
    "run_comparison",
    "run_controller",
    "simulate_continuous",
    "study_entry",
    "summary_row",
    "write_study",
]

#: The runs ``iss-kappa-<κ>`` of the proposed scheme: this tuning with another κ.
KAPPA_RUN_TUNING = "iss-tuning-1"
KAPPA_RUN_PREFIX = "iss-kappa-"

#: Columns of ``summary.csv``.
SUMMARY_COLUMNS = (
    "controller",
    "final_qe_norm",
    "integral_qe_norm",
    "settle_time_1e-2",
    "peak_udiff",
    "rms_udiff",
    "chattering",
    "wall_time_s",
    "max_qe_norm_last_1s",
    "compile_time_s",
)

#: Simulated span (s) of the untimed warm-up run before each timed one.
WARM_UP_SPAN = 0.01


@dataclass
class ComparisonScenario:
    """One comparison setting: model (controller and plant), reference, initial state, span.

    ``paper_gains``: use the paper's baseline gains (the 2-link arm) instead of the
    baselines' inertia-scaled defaults.
    """

    name: str
    model: RobotModel
    trajectory: Trajectory
    q0: Vector
    p0: Vector
    t0: float
    t_end: float
    paper_gains: bool = False
    description: str = ""


def paper_scenario(model: str | RobotModel = "urdf", t_end: float = 10.0) -> ComparisonScenario:
    """Section 5.4: the 2-link arm of 5.1 in absolute angles, t ∈ [0.01, t_end] s.

    ``model``: ``"urdf"`` (Pinocchio through r = Pθ), ``"closed_form"`` (:class:`PaperArm`)
    or a model.
    """
    from .paper import PAPER_P0, PAPER_Q0, paper_model

    robot = paper_model(model) if isinstance(model, str) else model
    return ComparisonScenario(
        name="two-link (section 5.4)",
        model=robot,
        trajectory=PaperTrajectory(),
        q0=np.array(PAPER_Q0, dtype=float),
        p0=np.array(PAPER_P0, dtype=float),
        t0=0.01,
        t_end=float(t_end),
        paper_gains=True,
        description="2-link arm of section 5.1, q(0.01) = (0, 0), p0 = (-1, 2), trajectory (54)",
    )


#: Bent configurations of the arms the study names (rad); other robots use their neutral pose.
BENT_CONFIGURATIONS: dict[str, tuple[float, ...]] = {
    "panda": (0.0, -0.4, 0.0, -2.0, 0.0, 1.8, 0.8),
    "ur5": (0.0, -1.2, 1.4, -1.6, -1.5, 0.0),
}


def arm_scenario(
    robot: str | RobotModel,
    *,
    t_end: float = 10.0,
    amplitude: float = 0.2,
    frequency: float = 0.2,
    offset: float = 0.2,
) -> ComparisonScenario:
    """An arm tracking q_d,i = c_i + A sin(2πf t + φ_i) about a bent configuration c.

    Phases spread over [0, π]; the arm starts at rest at q_d(0) + ``offset`` on every joint.
    """
    from ..models import load_robot

    model = load_robot(robot) if isinstance(robot, str) else robot
    n = model.nv
    name = robot if isinstance(robot, str) else type(model).__name__
    bent = BENT_CONFIGURATIONS.get(name) if isinstance(robot, str) else None
    center = np.array(bent, dtype=float) if bent and len(bent) == n else model.neutral()
    traj = SinusoidTrajectory(
        center, amplitude=amplitude, frequency=frequency, phase=np.linspace(0.0, np.pi, n)
    )
    q0 = traj.evaluate(0.0)[0] + offset
    return ComparisonScenario(
        name=str(name),
        model=model,
        trajectory=traj,
        q0=q0,
        p0=np.zeros(n),
        t0=0.0,
        t_end=float(t_end),
        paper_gains=False,
        description=f"{name}: sinusoid {amplitude:g} rad, {frequency:g} Hz about a bent "
        f"configuration, every joint {offset:g} rad off at rest at t = 0",
    )


@dataclass
class ControllerRun:
    """One controller's run: time series (N samples) and how it was simulated."""

    name: str
    label: str
    t: Vector
    qe_norm: Vector
    udiff_norm: Vector
    u: np.ndarray
    wall_time: float
    method: str
    result: SimulationResult | None = field(default=None, repr=False)
    #: wall time of the untimed warm-up run (s): numba's one-off compile of the kernels the
    #: run calls after an install (tens of seconds), else loading them from the disk cache
    compile_time: float = 0.0
    #: the controller was given the plant's true velocity (the oracle)
    uses_true_velocity: bool = False


@dataclass
class ComparisonStudy:
    """What :func:`run_comparison` returns: the runs (by name), the summary rows, the setting."""

    scenario: ComparisonScenario
    runs: dict[str, ControllerRun]
    summary: list[dict[str, Any]]
    options: dict[str, Any]
    files: dict[str, Path] = field(default_factory=dict)


def study_entry(name: str) -> ControllerEntry:
    """The registry entry behind the study's name ``name``: a registered controller, or
    :data:`KAPPA_RUN_TUNING`'s for ``iss-kappa-<κ>``.

    Raises:
        ConfigurationError: an unknown name (the message lists the registered ones).
    """
    if isinstance(name, str) and name.startswith(KAPPA_RUN_PREFIX):
        return controller_entry(KAPPA_RUN_TUNING)
    return controller_entry(name)


def _kappa_of(name: str, kappa: float | None) -> float | None:
    """κ of a run: ``kappa``, else the one an ``iss-kappa-<κ>`` name gives, else None."""
    if kappa is not None or not name.startswith(KAPPA_RUN_PREFIX):
        return None if kappa is None else float(kappa)
    try:
        return float(name[len(KAPPA_RUN_PREFIX) :])
    except ValueError:
        raise ConfigurationError(f"{name!r}: expected {KAPPA_RUN_PREFIX}<κ>") from None


def build_controller(
    name: str, scenario: ComparisonScenario, kappa: float | None = None
) -> PositionFeedbackController:
    """The controller ``name`` for ``scenario`` with the study's tuning (its entry's paper
    gains on the paper's arm, its arm gains elsewhere), κ replaced by ``kappa`` if given
    (or by the κ of an ``iss-kappa-<κ>`` name)."""
    kappa = _kappa_of(name, kappa)
    overrides = {} if kappa is None else {"kappa": kappa}
    return study_entry(name).build(
        scenario.model, scenario.trajectory, paper_gains=scenario.paper_gains, **overrides
    )


def record_times(t0: float, t1: float, rate: float = 100.0, dense_rate: float = 1000.0) -> Vector:
    """Output times: ``rate`` Hz over [t0, t1] (both included) and ``dense_rate`` Hz over the
    last second (for the chattering measure)."""
    coarse = np.linspace(t0, t1, max(2, round((t1 - t0) * rate) + 1))
    start = max(t0, t1 - 1.0)
    dense = np.linspace(start, t1, max(2, round((t1 - start) * dense_rate) + 1))
    return np.union1d(coarse, dense)


def fixed_step_of(name: str, fixed_step: float | None = None) -> float | None:
    """The RK4 step (s) the study integrates ``name`` with in continuous time: its entry's
    (``fixed_step`` instead, if given), or None for the adaptive solver."""
    step = study_entry(name).fixed_step
    return None if step is None else (step if fixed_step is None else float(fixed_step))


def simulate_continuous(
    name: str,
    ctrl: PositionFeedbackController,
    *,
    solver: dict[str, Any],
    fixed_step: float | None = None,
    **options: Any,
) -> SimulationResult:
    """The continuous-time run of the study's controller ``name``: a controller whose entry
    asks for a fixed step (the sliding mode [19], discontinuous) by fixed-step RK4 at that
    step (or ``fixed_step``), every other one by
    :func:`~isstrack_pin.simulation.continuous.simulate` with ``solver`` (its rtol, atol,
    method, ...). ``options`` (initial state, span, disturbance, noise, output times, ...) go
    to both."""
    step = fixed_step_of(name, fixed_step)
    if step is not None:
        from ..simulation.fixed_step import simulate_fixed_step

        return simulate_fixed_step(ctrl, step=step, **options)
    from ..simulation.continuous import simulate

    return simulate(ctrl, **options, **solver)


def run_controller(
    name: str,
    scenario: ComparisonScenario,
    *,
    disturbance: ArrayLike | None = None,
    noise_std: float | None = None,
    control_rate: float | None = None,
    kappa: float | None = None,
    seed: int = 0,
    rtol: float = 1e-6,
    atol: float = 1e-6,
    fixed_step: float | None = None,
    warm_up: bool = True,
) -> ControllerRun:
    """Simulate one controller of the study (see the module docstring for the solvers;
    ``fixed_step`` replaces the step of a controller integrated by fixed-step RK4).

    With ``warm_up``, the same run over the first :data:`WARM_UP_SPAN` s goes first, untimed,
    so that numba has compiled (or loaded) every kernel the run calls: ``wall_time`` is the
    simulation's alone and ``compile_time`` the warm-up's (the 35 s one-off compile after an
    install lands there, not in the comparison of wall times)."""
    from ..simulation.noise import MeasurementNoise
    from ..simulation.sample_and_hold import simulate_sampled

    compile_time = 0.0
    if warm_up:
        length = scenario.t_end - scenario.t0
        short = WARM_UP_SPAN if control_rate is None else max(WARM_UP_SPAN, 2.0 / control_rate)
        warm = dataclasses.replace(scenario, t_end=scenario.t0 + min(length, short))
        compile_time = time.perf_counter()
        run_controller(
            name, warm, disturbance=disturbance, noise_std=noise_std, control_rate=control_rate,
            kappa=kappa, seed=seed, rtol=rtol, atol=atol, fixed_step=fixed_step,
            warm_up=False,
        )  # fmt: skip
        compile_time = time.perf_counter() - compile_time
    entry = study_entry(name)
    ctrl = build_controller(name, scenario, kappa)
    n = scenario.model.nv
    delta = None if disturbance is None else as_vector(disturbance, n, "disturbance")
    oracle = bool(ctrl.uses_true_velocity)
    span = (scenario.t0, scenario.t_end)
    common: dict[str, Any] = dict(q0=scenario.q0, p0=scenario.p0, t_span=span, disturbance=delta)
    wall = time.perf_counter()
    if control_rate is not None:
        result = simulate_sampled(
            ctrl,
            rate=control_rate,
            noise_std=noise_std if noise_std else None,
            seed=seed,
            oracle_velocity=oracle,
            **common,
        )
        method = f"sampled loop at {control_rate:g} Hz, torque held, RK4 plant"
    else:
        noise = MeasurementNoise(noise_std, n, span, seed=seed) if noise_std else None
        result = simulate_continuous(
            name,
            ctrl,
            solver={"rtol": rtol, "atol": atol, "method": "RK45"},
            fixed_step=fixed_step,
            noise=noise,
            t_eval=record_times(*span),
            oracle_velocity=oracle,
            **common,
        )
        step = fixed_step_of(name, fixed_step)
        method = (
            f"RK4, fixed step {step:g} s"
            if step is not None
            else f"RK45, rtol {rtol:g}, atol {atol:g}"
        )
    wall = time.perf_counter() - wall
    run_kappa = _kappa_of(name, kappa)
    label = entry.label if run_kappa is None else f"{entry.label}, κ = {run_kappa:g}"
    return ControllerRun(
        name=name,
        label=label,
        t=result.t,
        qe_norm=result.qe_norm,
        udiff_norm=np.linalg.norm(result.u - result.u_d, axis=1),
        u=result.u,
        wall_time=wall,
        method=method,
        result=result,
        compile_time=compile_time,
        uses_true_velocity=oracle,
    )


def summary_row(run: ControllerRun, settle_level: float = 1e-2) -> dict[str, Any]:
    """The summary numbers of one run (columns :data:`SUMMARY_COLUMNS`).

    ``settle_time_1e-2``: the time (s, on the run's clock) after which ‖q_e‖ stays below
    ``settle_level``; NaN if it never does. ``chattering``: total variation Σ‖u_{k+1} − u_k‖₁
    of the recorded u over the last second, per second (N·m/s; recorded at 1 kHz there, so
    a lower bound for a signal switching faster). ``rms_udiff``: RMS of ‖u − u_d‖ over the run.
    ``wall_time_s``: the run's simulation; ``compile_time_s``: its untimed warm-up (numba's
    one-off compile, or loading the compiled kernels), kept apart.
    """
    t, e, d = run.t, run.qe_norm, run.udiff_norm
    above = np.flatnonzero(e >= settle_level)
    if above.size == 0:
        settle = float(t[0])
    elif above[-1] == t.size - 1:
        settle = float("nan")
    else:
        settle = float(t[above[-1] + 1])
    last = t >= t[-1] - 1.0
    tv = float(np.abs(np.diff(run.u[last], axis=0)).sum())
    span_last = float(t[last][-1] - t[last][0])
    span = float(t[-1] - t[0])
    return {
        "controller": run.name,
        "final_qe_norm": float(e[-1]),
        "integral_qe_norm": float(np.trapezoid(e, t)),
        "settle_time_1e-2": settle,
        "peak_udiff": float(d.max()),
        "rms_udiff": float(np.sqrt(np.trapezoid(d**2, t) / span)),
        "chattering": tv / span_last if span_last > 0 else float("nan"),
        "wall_time_s": float(run.wall_time),
        "max_qe_norm_last_1s": float(e[last].max()),
        "compile_time_s": float(run.compile_time),
    }


def run_comparison(
    scenario: ComparisonScenario | None = None,
    *,
    controllers: Sequence[str] | None = None,
    disturbance: ArrayLike | None = None,
    noise_std: float | None = None,
    control_rate: float | None = None,
    iss_kappas: Sequence[float] = (),
    seed: int = 0,
    out_dir: str | os.PathLike | None = None,
    progress: Any = None,
) -> ComparisonStudy:
    """Run the study and (with ``out_dir``) write ``<name>.csv`` and ``summary.csv``
    (Figure 7: :func:`isstrack_pin.plots.comparison.plot_figure7`).

    Args:
        scenario: default :func:`paper_scenario` (section 5.4).
        controllers: names of :mod:`isstrack_pin.control.registry` (default all, in its
            order).
        disturbance: constant δ_{p0} (shape (n,)), entering the plant as −δ.
        noise_std: std (rad) of Gaussian noise on the measured q (continuous time: a smooth
            spline through samples at 1 kHz; sampled loop: white per sample).
        control_rate: run every controller in the sampled loop at this rate (Hz).
        iss_kappas: extra runs of the proposed scheme with tuning 1's α, K_p, K_d and these κ
            (named ``iss-kappa-<κ>``), e.g. to show the steady error under δ shrink with κ.
        progress: called as ``progress(name)`` before each run (e.g. ``print``).
    """
    scenario = scenario if scenario is not None else paper_scenario()
    names = list(controller_names() if controllers is None else controllers)
    for name in names:
        controller_entry(name)  # an unknown name: the error lists the registered ones
    if noise_std is not None and (not np.isfinite(noise_std) or noise_std < 0):
        raise ConfigurationError(f"noise std must be finite and ≥ 0, got {noise_std!r}")
    jobs: list[tuple[str, float | None]] = [(name, None) for name in names]
    jobs += [(f"iss-kappa-{float(k):g}", float(k)) for k in iss_kappas]
    runs: dict[str, ControllerRun] = {}
    for name, kappa in jobs:
        if progress is not None:
            progress(name)
        runs[name] = run_controller(
            name,
            scenario,
            disturbance=disturbance,
            noise_std=noise_std,
            control_rate=control_rate,
            kappa=kappa,
            seed=seed,
        )
    study = ComparisonStudy(
        scenario=scenario,
        runs=runs,
        summary=[summary_row(r) for r in runs.values()],
        options=dict(
            disturbance=None if disturbance is None else np.asarray(disturbance).tolist(),
            noise_std=noise_std,
            control_rate=control_rate,
            seed=seed,
        ),
    )
    if out_dir is not None:
        study.files = write_study(study, out_dir)
    return study


def write_study(study: ComparisonStudy, out_dir: str | os.PathLike) -> dict[str, Path]:
    """``<name>.csv`` (t, qe_norm, udiff_norm, u_1…u_n) per run and ``summary.csv`` in
    ``out_dir`` (created)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    for name, run in study.runs.items():
        path = out / f"{name}.csv"
        n = run.u.shape[1]
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t", "qe_norm", "udiff_norm", *[f"u_{i + 1}" for i in range(n)]])
            for k in range(run.t.size):
                w.writerow(
                    [repr(float(x)) for x in (run.t[k], run.qe_norm[k], run.udiff_norm[k])]
                    + [repr(float(x)) for x in run.u[k]]
                )
        files[name] = path
    path = out / "summary.csv"
    with path.open("w", newline="") as fh:
        table = csv.DictWriter(fh, fieldnames=list(SUMMARY_COLUMNS))
        table.writeheader()
        for row in study.summary:
            table.writerow(
                {k: (v if isinstance(v, str) else repr(float(v))) for k, v in row.items()}
            )
    files["summary"] = path
    return files


def format_summary(rows: Sequence[dict[str, Any]]) -> str:
    """The summary as an aligned text table (for the terminal and the README)."""
    head = [
        "controller",
        "final ‖q_e‖",
        "∫‖q_e‖dt",
        "settle 1e-2 (s)",
        "peak ‖u−u_d‖",
        "rms ‖u−u_d‖",
        "chattering (N·m/s)",
        "wall (s)",
    ]
    keys = SUMMARY_COLUMNS[1:8]
    body = []
    for r in rows:
        cells = [r["controller"]]
        for k in keys:
            v = r[k]
            cells.append("never" if k == "settle_time_1e-2" and not np.isfinite(v) else f"{v:.3g}")
        body.append(cells)
    widths = [max(len(str(c)) for c in col) for col in zip(head, *body, strict=False)]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(head, widths, strict=True))]
    lines += ["  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)) for row in body]
    return "\n".join(lines)
