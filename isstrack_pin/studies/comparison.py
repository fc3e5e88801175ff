"""The comparison study of section 5.4 (Figure 7) and its extensions beyond the paper.

Every controller runs from the same initial state on the same plant; for each the study
records ‖q − q_d‖, ‖u − u_d‖ (u_d the nominal input of eq 57) and u, and summarises them.

Default scenario (:func:`paper_scenario`): section 5.4 exactly as its authors ran it — the
setup of 5.1 (q(t₀) = (0, 0), p₀(t₀) = (−1, 2), p̂(t₀) = 0, trajectory (54)), t from
t₀ = 0.01 s to 10 s, δ = 0, the paper's gains for every baseline and the two tunings of the
proposed scheme. Options: a constant disturbance δ (entering as −δ, as in
:func:`~isstrack_pin.simulation.continuous.simulate`), Gaussian noise on the measured q, a sampled
loop
at a given rate with the torque held (each controller's ``step``, via
:func:`~isstrack_pin.simulation.sampled.simulate_sampled`), and any arm (:func:`arm_scenario`:
a sinusoid about a bent configuration, every joint 0.2 rad off at the start, the baselines'
inertia-scaled defaults).

Integration (continuous time): scipy's RK45 with rtol = atol = 10⁻⁶, the tolerances of the
authors' MATLAB ode45 runs (AbsTol left at its default 10⁻⁶), except the sliding mode [19],
whose discontinuous law is integrated by fixed-step RK4 (:mod:`isstrack_pin.simulation.fixed_step`).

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
from ..control.baselines import (
    PAPER_GAINS_11,
    PAPER_GAINS_17,
    PAPER_GAINS_18,
    PAPER_GAINS_19,
    DirtyDerivativeController,
    FilteredQuantityController,
    FiniteTimeController,
    SlidingModeController,
    VelocityOracleController,
)
from ..control.interface import PositionFeedbackController
from ..control.iss_controller import ISSTrackingController
from ..exceptions import ConfigurationError
from ..models.base import RobotModel
from ..simulation.result import SimulationResult
from ..trajectories import PaperTrajectory, SinusoidTrajectory, Trajectory

__all__ = [
    "BENT_CONFIGURATIONS",
    "CONTROLLER_NAMES",
    "ISS_TUNINGS",
    "LABELS",
    "SLIDING_MODE_STEP",
    "SUMMARY_COLUMNS",
    "ComparisonStudy",
    "ControllerRun",
    "Scenario",
    "arm_scenario",
    "build_controller",
    "format_summary",
    "paper_scenario",
    "record_times",
    "run_comparison",
    "run_controller",
    "simulate_continuous",
    "summary_row",
    "write_study",
]

#: The study's controllers, in the order of the summary table.
CONTROLLER_NAMES = (
    "iss-tuning-1",
    "iss-tuning-2",
    "filtered-17",
    "finite-time-18",
    "sliding-mode-19",
    "dirty-derivative-11",
    "oracle-velocity",
)

#: Legend labels with the paper's reference numbers.
LABELS = {
    "iss-tuning-1": "proposed, tuning 1",
    "iss-tuning-2": "proposed, tuning 2",
    "filtered-17": "filtered quantity [17]",
    "finite-time-18": "finite time [18]",
    "sliding-mode-19": "sliding mode [19]",
    "dirty-derivative-11": "dirty derivative [11]",
    "oracle-velocity": "oracle (uses true velocity)",
}

#: The two tunings of section 5.4 (κ, α, K_d, K_p).
ISS_TUNINGS: dict[str, dict[str, float]] = {
    "iss-tuning-1": {"kappa": 1.0, "alpha": 0.1, "K_d": 10.0, "K_p": 6.0},
    "iss-tuning-2": {"kappa": 0.3, "alpha": 0.18, "K_d": 0.3, "K_p": 1.4},
}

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

#: Fixed RK4 step (s) for the sliding mode [19] in continuous time.
SLIDING_MODE_STEP = 1e-3


@dataclass
class Scenario:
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


def paper_scenario(model: str | RobotModel = "urdf", t_end: float = 10.0) -> Scenario:
    """Section 5.4: the 2-link arm of 5.1 in absolute angles, t ∈ [0.01, t_end] s.

    ``model``: ``"urdf"`` (Pinocchio through r = Pθ), ``"closed_form"`` (:class:`PaperArm`)
    or a model.
    """
    from .paper import PAPER_P0, PAPER_Q0, paper_model

    robot = paper_model(model) if isinstance(model, str) else model
    return Scenario(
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
) -> Scenario:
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
    return Scenario(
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


@dataclass
class ComparisonStudy:
    """What :func:`run_comparison` returns: the runs (by name), the summary rows, the setting."""

    scenario: Scenario
    runs: dict[str, ControllerRun]
    summary: list[dict[str, Any]]
    options: dict[str, Any]
    files: dict[str, Path] = field(default_factory=dict)


def build_controller(
    name: str, scenario: Scenario, kappa: float | None = None
) -> tuple[PositionFeedbackController, dict]:
    """The controller ``name`` for ``scenario`` and its ``reset`` keyword arguments."""
    model, traj, paper = scenario.model, scenario.trajectory, scenario.paper_gains
    if name in ISS_TUNINGS or name.startswith("iss-kappa-"):
        gains = dict(ISS_TUNINGS.get(name, ISS_TUNINGS["iss-tuning-1"]))
        if kappa is not None:
            gains["kappa"] = float(kappa)
        return ISSTrackingController(model, traj, **gains), {"p_hat0": np.zeros(model.nv)}
    classes = {
        "filtered-17": (FilteredQuantityController, PAPER_GAINS_17),
        "finite-time-18": (FiniteTimeController, PAPER_GAINS_18),
        "sliding-mode-19": (SlidingModeController, PAPER_GAINS_19),
        "dirty-derivative-11": (DirtyDerivativeController, PAPER_GAINS_11),
        "oracle-velocity": (VelocityOracleController, {}),
    }
    if name not in classes:
        raise ConfigurationError(
            f"unknown controller {name!r}; choose from {', '.join(CONTROLLER_NAMES)}"
        )
    cls, paper_gains = classes[name]
    return cls(model, traj, **(paper_gains if paper else {})), {}


def record_times(t0: float, t1: float, rate: float = 100.0, dense_rate: float = 1000.0) -> Vector:
    """Output times: ``rate`` Hz over [t0, t1] (both included) and ``dense_rate`` Hz over the
    last second (for the chattering measure)."""
    coarse = np.linspace(t0, t1, max(2, round((t1 - t0) * rate) + 1))
    start = max(t0, t1 - 1.0)
    dense = np.linspace(start, t1, max(2, round((t1 - start) * dense_rate) + 1))
    return np.union1d(coarse, dense)


def simulate_continuous(
    name: str,
    ctrl: PositionFeedbackController,
    *,
    solver: dict[str, Any],
    sliding_mode_step: float = SLIDING_MODE_STEP,
    **options: Any,
) -> SimulationResult:
    """The continuous-time run of the study's controller ``name``: the sliding mode [19]
    (discontinuous) by fixed-step RK4 at ``sliding_mode_step``, every other one by
    :func:`~isstrack_pin.simulation.continuous.simulate` with ``solver`` (its rtol, atol, method,
    ...).
    ``options`` (initial state, span, disturbance, noise, output times, ...) go to both."""
    if name == "sliding-mode-19":
        from ..simulation.fixed_step import simulate_fixed_step

        return simulate_fixed_step(ctrl, step=sliding_mode_step, **options)
    from ..simulation.continuous import simulate

    return simulate(ctrl, **options, **solver)


def run_controller(
    name: str,
    scenario: Scenario,
    *,
    disturbance: ArrayLike | None = None,
    noise_std: float | None = None,
    control_rate: float | None = None,
    kappa: float | None = None,
    seed: int = 0,
    rtol: float = 1e-6,
    atol: float = 1e-6,
    sliding_mode_step: float = SLIDING_MODE_STEP,
    warm_up: bool = True,
) -> ControllerRun:
    """Simulate one controller of the study (see the module docstring for the solvers).

    With ``warm_up``, the same run over the first :data:`WARM_UP_SPAN` s goes first, untimed,
    so that numba has compiled (or loaded) every kernel the run calls: ``wall_time`` is the
    simulation's alone and ``compile_time`` the warm-up's (the 35 s one-off compile after an
    install lands there, not in the comparison of wall times)."""
    from ..simulation.continuous import MeasurementNoise
    from ..simulation.sampled import simulate_sampled

    compile_time = 0.0
    if warm_up:
        length = scenario.t_end - scenario.t0
        short = WARM_UP_SPAN if control_rate is None else max(WARM_UP_SPAN, 2.0 / control_rate)
        warm = dataclasses.replace(scenario, t_end=scenario.t0 + min(length, short))
        compile_time = time.perf_counter()
        run_controller(
            name, warm, disturbance=disturbance, noise_std=noise_std, control_rate=control_rate,
            kappa=kappa, seed=seed, rtol=rtol, atol=atol, sliding_mode_step=sliding_mode_step,
            warm_up=False,
        )  # fmt: skip
        compile_time = time.perf_counter() - compile_time
    ctrl, init = build_controller(name, scenario, kappa)
    n = scenario.model.nv
    delta = None if disturbance is None else as_vector(disturbance, n, "disturbance")
    oracle = bool(ctrl.uses_true_velocity)
    span = (scenario.t0, scenario.t_end)
    common: dict[str, Any] = dict(
        q0=scenario.q0, p0=scenario.p0, t_span=span, disturbance=delta, controller_init=init
    )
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
            sliding_mode_step=sliding_mode_step,
            noise=noise,
            t_eval=record_times(*span),
            oracle_velocity=oracle,
            **common,
        )
        method = (
            f"RK4, fixed step {sliding_mode_step:g} s"
            if name == "sliding-mode-19"
            else f"RK45, rtol {rtol:g}, atol {atol:g}"
        )
    wall = time.perf_counter() - wall
    label = LABELS.get(name, f"proposed, tuning 1, κ = {kappa:g}" if kappa else name)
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
    scenario: Scenario | None = None,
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
        controllers: names from :data:`CONTROLLER_NAMES` (default all).
        disturbance: constant δ_{p0} (shape (n,)), entering the plant as −δ.
        noise_std: std (rad) of Gaussian noise on the measured q (continuous time: a smooth
            spline through samples at 1 kHz; sampled loop: white per sample).
        control_rate: run every controller in the sampled loop at this rate (Hz).
        iss_kappas: extra runs of the proposed scheme with tuning 1's α, K_p, K_d and these κ
            (named ``iss-kappa-<κ>``), e.g. to show the steady error under δ shrink with κ.
        progress: called as ``progress(name)`` before each run (e.g. ``print``).
    """
    scenario = scenario if scenario is not None else paper_scenario()
    names = list(CONTROLLER_NAMES if controllers is None else controllers)
    for name in names:
        if name not in CONTROLLER_NAMES:
            raise ConfigurationError(
                f"unknown controller {name!r}; choose from {', '.join(CONTROLLER_NAMES)}"
            )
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
        w = csv.DictWriter(fh, fieldnames=list(SUMMARY_COLUMNS))
        w.writeheader()
        for row in study.summary:
            w.writerow({k: (v if isinstance(v, str) else repr(float(v))) for k, v in row.items()})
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
