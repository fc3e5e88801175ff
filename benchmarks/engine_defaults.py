"""The sampled loop against the continuous one with plants stepped as engines step by default,
across control rates, for both sampled schemes (issue 19, item 4).

Scenarios (docs/engines.md, "Engines at their default rates"):

* ``panda``: ``load_robot("panda")``, ISSTrackingController (α = 0.1, K_p = 6, K_d = 10,
  κ = 5), q_d = c + 0.3 sin(2π·0.25 t + φ_i) about the bent c (q₄ = −2), φ_i evenly spaced
  in [0, π], starting 0.2 rad off the reference with p(0) = 0 (the scenario of "Measured
  agreement").
* ``kuka``: pybullet_data's ``kuka_iiwa/model.urdf`` (joint damping 0.5 on a joint of inertia
  about 1e-3), the same gains and reference shape about c with c₂ = 0.5, c₄ = −1, starting
  0.1 rad off.

For each control rate (100, 240, 500, 1000 Hz), each plant

* ``rk4``: the library's model, RK4 with plant steps of at most 0.25 ms (the accurate plant),
* ``semi-implicit-euler``: the library's model, semi-implicit Euler, one step per period,
* ``mujoco-euler`` / ``mujoco-implicitfast``: MuJoCo, one step per period (MuJoCo's default
  integrator is Euler at its own ``timestep``),
* ``pybullet``: PyBullet, one step per period (its default is 240 Hz),
* ``pybullet-2ms``: PyBullet with steps of at most 2 ms (``substeps`` = 5 at 100 Hz, 3 at
  240 Hz, 1 at 500 and 1000 Hz): what keeps its explicit joint damping stable on KUKA,

and each ``sampled_scheme`` (``heun``, ``exponential``) it records the final ‖q_e‖, the
largest ‖q_e‖ over the last second, their ratio to the continuous loop's (``simulate``, the
same controller and initial state), the largest joint speed |q̇_i| of the run, the
library's warnings (IsstrackWarning subclasses, by class name) and, for a run that raises,
the error's class and first line. Plants whose engine is not installed are recorded as
skipped with the reason.

    python benchmarks/engine_defaults.py [--robots panda kuka] [--rates 100 240 500 1000]
        [--plants ...] [--schemes heun exponential] [--t-end 3] [--out engine_defaults.json]

3.5–5 minutes on two shared cores with the defaults (numba's first compile of the Heun
kernels adds about two minutes once; set NUMBA_CACHE_DIR).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from isstrack_pin import (
    ISSTrackingController,
    ModelPlant,
    SinusoidTrajectory,
    load_robot,
    simulate,
    simulate_sampled,
)
from isstrack_pin.exceptions import IsstrackWarning

GAINS = {"alpha": 0.1, "K_p": 6.0, "K_d": 10.0, "kappa": 5.0}
AMPLITUDE, FREQUENCY = 0.3, 0.25
RATES = (100.0, 240.0, 500.0, 1000.0)
SCHEMES = ("heun", "exponential")
#: the RK4 plant's longest step (s): accurate for both arms (KUKA's h·d/m ≈ 0.13 there)
RK4_STEP = 2.5e-4
#: the sub-stepped PyBullet plant's longest step (s): its explicit joint damping is stable
#: while h·d/m < 2 (KUKA's last joint: d/m ≈ 0.5/9.5e-4 1/s, so h < 3.8 ms)
SUBSTEP = 2e-3
#: the last stretch of the run whose largest ‖q_e‖ is reported (s)
LAST = 1.0


@dataclass(frozen=True)
class Scenario:
    """A robot, its reference centre (joint index → value) and the initial offset (rad)."""

    name: str
    load: Callable[[], object]
    centre: dict[int, float]
    offset: float


def _kuka():
    import pybullet_data

    return load_robot(str(Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"))


SCENARIOS = {
    "panda": Scenario("panda", lambda: load_robot("panda"), {3: -2.0}, 0.2),
    "kuka": Scenario("kuka", _kuka, {1: 0.5, 3: -1.0}, 0.1),
}


def _model_plant(integrator: str, per_period: Callable[[float], int]):
    return lambda model, rate: ModelPlant(model, integrator, per_period(rate))


def _mujoco(integrator: str):
    def build(model, rate):
        from isstrack_pin import MujocoPlant

        return MujocoPlant(model, integrator=integrator, substeps=1)

    return build


def _pybullet(per_period: Callable[[float], int]):
    def build(model, rate):
        from isstrack_pin import PyBulletPlant

        return PyBulletPlant(model, substeps=per_period(rate))

    return build


def _steps_at_most(step: float, least: int = 1) -> Callable[[float], int]:
    """Plant steps per period so that each is at most ``step`` seconds long."""
    return lambda rate: max(least, math.ceil(1.0 / (rate * step) - 1e-9))


#: plant key → (label, builder(model, rate) → Plant)
PLANTS = {
    "rk4": (
        f"Pinocchio RK4, steps ≤ {RK4_STEP * 1e3:g} ms",
        _model_plant("rk4", _steps_at_most(RK4_STEP, least=4)),
    ),
    "semi-implicit-euler": (
        "Pinocchio semi-implicit Euler, 1 step/period",
        _model_plant("semi-implicit-euler", lambda rate: 1),
    ),
    "mujoco-euler": ("MuJoCo Euler, 1 step/period", _mujoco("Euler")),
    "mujoco-implicitfast": ("MuJoCo implicitfast, 1 step/period", _mujoco("implicitfast")),
    "pybullet": ("PyBullet, 1 step/period", _pybullet(lambda rate: 1)),
    "pybullet-2ms": (
        f"PyBullet, steps ≤ {SUBSTEP * 1e3:g} ms",
        _pybullet(_steps_at_most(SUBSTEP)),
    ),
}


@dataclass
class Run:
    """One sampled (or the continuous) run's outcome."""

    robot: str
    plant: str
    rate: float | None
    scheme: str | None
    status: str  # "ok", "error" or "skipped"
    final_qe: float | None = None
    max_qe_last: float | None = None
    ratio_final: float | None = None
    ratio_max_last: float | None = None
    max_abs_qdot: float | None = None  # largest |q̇_i| over the run (rad/s): PyBullet clamps at 100
    warnings: list[str] = field(default_factory=list)
    error: str | None = None
    message: str | None = None
    wall_s: float | None = None


def _setup(sc: Scenario):
    model = sc.load()
    centre = model.neutral()
    for i, value in sc.centre.items():
        centre[i] = value
    phase = np.linspace(0.0, np.pi, model.nv)
    ref = SinusoidTrajectory(centre, AMPLITUDE, FREQUENCY, phase=phase)
    q0 = ref.evaluate(0.0)[0] + sc.offset
    return model, ref, q0


def _measure(result, t_end: float) -> tuple[float, float]:
    """(final ‖q_e‖, largest ‖q_e‖ over the last second)."""
    t, qe = np.asarray(result.t), np.asarray(result.qe_norm)
    return float(qe[-1]), float(qe[t >= t_end - LAST - 1e-9].max())


def _recorded(caught) -> list[str]:
    """The library's warnings of a run, each class once, in order of first appearance."""
    names = [type(w.message).__name__ for w in caught if isinstance(w.message, IsstrackWarning)]
    return list(dict.fromkeys(names))


def continuous_run(sc: Scenario, t_end: float) -> Run:
    model, ref, q0 = _setup(sc)
    ctrl = ISSTrackingController(model, ref, **GAINS)
    wall = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = simulate(ctrl, q0=q0, p0=np.zeros(model.nv), t_span=(0.0, t_end), sample_rate=1000)
    final, last = _measure(res, t_end)
    return Run(sc.name, "continuous", None, None, "ok", final, last,
               warnings=_recorded(caught), wall_s=time.perf_counter() - wall)  # fmt: skip


def sampled_run(sc: Scenario, plant_key: str, rate: float, scheme: str, t_end: float,
                base: Run) -> Run:  # fmt: skip
    model, ref, q0 = _setup(sc)
    run = Run(sc.name, plant_key, rate, scheme, "ok")
    try:
        plant = PLANTS[plant_key][1](model, rate)
    except ImportError as exc:  # MissingExtraError is one: the engine's extra is absent
        run.status, run.error, run.message = "skipped", type(exc).__name__, str(exc)
        return run
    ctrl = ISSTrackingController(model, ref, **GAINS, sampled_scheme=scheme)
    wall = time.perf_counter()
    with plant, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            res = simulate_sampled(ctrl, q0=q0, p0=np.zeros(model.nv), t_span=(0.0, t_end),
                                   rate=rate, plant=plant)  # fmt: skip
        except Exception as exc:  # recorded, not raised: the table shows what failed
            run.status, run.error = "error", type(exc).__name__
            run.message = str(exc).splitlines()[0][:300] if str(exc) else ""
        else:
            run.final_qe, run.max_qe_last = _measure(res, t_end)
            run.max_abs_qdot = float(np.abs(res.qdot).max())
            run.ratio_final = run.final_qe / base.final_qe
            run.ratio_max_last = run.max_qe_last / base.max_qe_last
    run.warnings = _recorded(caught)
    run.wall_s = time.perf_counter() - wall
    return run


#: short marks of the library's warnings in the table
MARKS = {"SampledLoopStiffnessWarning": "S", "SampledLoopHealthWarning": "H"}


def cell(run: Run) -> str:
    """final ‖q_e‖ (its ratio to the continuous loop's, the ratio of the largest ‖q_e‖ over
    the last second), the warnings' marks; or the error's class."""
    marks = "".join(MARKS.get(w, f"[{w}]") for w in run.warnings)
    marks = f" ⚠{marks}" if marks else ""
    if run.status == "skipped":
        return f"skipped ({run.error})"
    if run.status == "error":
        return f"✗ {run.error}{marks}"
    return f"{run.final_qe:.2e} ({run.ratio_final:.2f}×, {run.ratio_max_last:.2f}×){marks}"


def table(runs: list[Run], rates: list[float]) -> str:
    """The markdown table: one row per robot, plant and scheme, one column per rate."""
    head = "| robot | plant | scheme | " + " | ".join(f"{r:g} Hz" for r in rates) + " |"
    lines = [head, "|" + " --- |" * (3 + len(rates))]
    by_key = {(r.robot, r.plant, r.scheme, r.rate): r for r in runs if r.rate is not None}
    for base in (r for r in runs if r.plant == "continuous"):
        note = f" ⚠{''.join(MARKS.get(w, w) for w in base.warnings)}" if base.warnings else ""
        lines.append(
            f"| {base.robot} | continuous (simulate) | — | "
            + " | ".join(f"{base.final_qe:.2e}{note}" for _ in rates)
            + " |"
        )
        for plant_key, (label, _) in PLANTS.items():
            for scheme in SCHEMES:
                row = [by_key.get((base.robot, plant_key, scheme, rate)) for rate in rates]
                if all(r is None for r in row):
                    continue
                cells = " | ".join("—" if r is None else cell(r) for r in row)
                lines.append(f"| {base.robot} | {label} | {scheme} | {cells} |")
    return "\n".join(lines)


def _machine() -> str:
    """The CPU model and the number of cores (Linux), else the platform's words."""
    try:
        info = Path("/proc/cpuinfo").read_text()
        cpu = next(ln.split(":", 1)[1].strip() for ln in info.splitlines() if "model name" in ln)
    except (OSError, StopIteration):
        cpu = platform.processor() or platform.machine()
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    parser.add_argument("--rates", nargs="+", type=float, default=list(RATES))
    parser.add_argument("--plants", nargs="+", default=list(PLANTS), choices=list(PLANTS))
    parser.add_argument("--schemes", nargs="+", default=list(SCHEMES), choices=list(SCHEMES))
    parser.add_argument("--t-end", type=float, default=3.0)
    parser.add_argument("--out", type=Path, default=Path(__file__).with_suffix(".json"))
    parser.add_argument(
        "--from-json", type=Path, default=None, metavar="FILE", help="print FILE's table only"
    )
    args = parser.parse_args()
    if args.from_json is not None:
        stored = json.loads(args.from_json.read_text())
        runs = [Run(**r) for r in stored["runs"]]
        rates = sorted({r.rate for r in runs if r.rate is not None})
        print(table(runs, rates))
        print(f"\n{stored['machine']}, {stored['date']}, {stored['wall_s']:.0f} s")
        return

    started = time.perf_counter()
    runs: list[Run] = []
    for name in args.robots:
        sc = SCENARIOS[name]
        base = continuous_run(sc, args.t_end)
        runs.append(base)
        print(f"{name}: continuous final ‖q_e‖ = {base.final_qe:.3e} ({base.wall_s:.1f} s)")
        for plant_key in args.plants:
            for scheme in args.schemes:
                for rate in args.rates:
                    run = sampled_run(sc, plant_key, rate, scheme, args.t_end, base)
                    runs.append(run)
                    print(f"  {plant_key:20s} {scheme:11s} {rate:6g} Hz  {cell(run)}"
                          f"  ({run.wall_s or 0:.1f} s)", flush=True)  # fmt: skip
    total = time.perf_counter() - started
    out = {
        "scenario": {
            "gains": GAINS,
            "amplitude": AMPLITUDE,
            "frequency_hz": FREQUENCY,
            "phase": "linspace(0, pi, n)",
            "centres": {n: SCENARIOS[n].centre for n in args.robots},
            "offsets": {n: SCENARIOS[n].offset for n in args.robots},
            "p0": 0.0,
            "t_end": args.t_end,
            "last_window_s": LAST,
            "rk4_step_s": RK4_STEP,
        },
        "plants": {k: PLANTS[k][0] for k in args.plants},
        "machine": _machine(),
        "python": platform.python_version(),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "wall_s": total,
        "runs": [asdict(r) for r in runs],
    }
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print()
    print(table(runs, args.rates))
    print(f"\n{len(runs)} runs in {total:.0f} s; written to {args.out}")


if __name__ == "__main__":
    main()
