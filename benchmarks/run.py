# ruff: noqa: E402  (the BLAS thread settings must precede the numpy import)
"""The speed benchmark of issue 11: one command, a table, a JSON record and a log-log plot.

    python benchmarks/run.py [--quick] [--out FILE.json] [--plot FILE.png]

(defaults: benchmarks/results.json and docs/step_time_vs_n.png).

For the 2-link arm (the paper's model, absolute angles), UR5, Panda and synthetic serial
chains of 12, 24 and 48 DOF built here, it measures

* the floor: the calls issue 11 counts as unavoidable (one CRBA, one generalised gravity, n
  Coriolis matrices at unit velocities, one ``numpy.linalg.eigh``). With the kernels the
  library no longer makes the n Coriolis calls: ∂M/∂q comes from one compiled pass of
  forward kinematics (:mod:`isstrack_pin.models.kinematic_tree`), timed here too against
  those calls;
* the evaluation the simulator makes at a new configuration (``flow_margin`` + ``evaluate``,
  geometry included), median and 99th percentile, and its ratio to the floor;
* the same evaluation by the plain forms called directly, the numpy formulas the compiled
  kernels are the twins of (:func:`~isstrack_pin.geometry.momentum.momentum_factors`, the
  observer's ``flow_margin_plain``, :func:`~isstrack_pin.control.law.tracking_law`);
* the sampled-data ``step(t, q)`` a robot loop calls;

* the peers of issue 20 (:mod:`peers`), interleaved with ``step`` in the same rounds and
  printed as ratios to it: Pinocchio's CRBA + generalised gravity + ``eigh`` (what the step
  cannot avoid), a computed-torque law and a PD + gravity law on Pinocchio (plain Python; they
  need the velocity, which the library's controller does not get) and, for the Panda with
  ``pydrake`` installed (``pip install ".[bench]"``), Drake's ``InverseDynamicsController``
  step and its mass matrix + gravity + ``eigh`` on the same URDF (timed only after Drake's M
  and gravity are checked equal to Pinocchio's to 1e-12);

then the paper scenario (section 5, κ = 5, 20 s, rtol 1e-6, the whole ``run_paper``) and a
Panda 10 s tracking run (the ``isstrack run panda`` defaults): wall times, recording time and
the solver's evaluation counts. Timings call each measured function in blocks of 25 back-to-back
calls (warm caches, as in a control loop) and interleave the blocks of the different
functions in one process; the rounds go over all robots in turn, so that each robot's rounds
are spread over the whole run; each figure is the median of the best of five rounds, and
wall times are the fastest of several runs (timeit's convention: on shared cores the slower
rounds measure other processes). After the rounds, the Panda's ``step`` and the
computed-torque peer are timed paced at 1 kHz by sleeping until each deadline, next to the
same calls in a tight loop (:mod:`paced`), and fresh processes time the import, the first
torque with the compiled cache in place and, without ``--quick``, the first torque on an empty
numba cache (:mod:`fresh_process`; ``--no-cold`` skips that minute). The JSON records the load.
"""

from __future__ import annotations

import os

# one BLAS thread, as in a control loop (threaded BLAS on tiny matrices only adds contention)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import datetime
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import scipy

import isstrack_pin
from isstrack_pin import (
    ISSTrackingController,
    SinusoidTrajectory,
    load_robot,
    paper_model,
    run_paper,
    simulate,
)
from isstrack_pin import kernels as _kernels
from isstrack_pin.geometry.momentum import MomentumGeometry, momentum_factors
from isstrack_pin.models.pinocchio_model import LoadInfo, PinocchioModel

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the benchmark's own modules
from fresh_process import fresh_process_times
from paced import paced_against_tight
from peers import drake_peers, pinocchio_peers

TARGETS = {
    "panda_eval_ratio": 1.5,
    "panda_eval_us": 50.0,
    "two_link_eval_us": 25.0,
    "two_link_eval_ratio": 3.0,
    "chain48_ratio": 2.0,
    "chain48_us": 5000.0,
    "chain48_step_ratio": 2.0,
    "chain48_step_us": 5000.0,
    "paper_s": 0.3,
    "paper_record_share": 0.2,
    "panda_run_s": 1.0,
    "panda_step_ratio": 2.5,
    "panda_step_us": 80.0,
    "two_link_step_ratio": 5.0,
}

#: Issue 20's targets that this benchmark measures (the step against its peers, the paced
#: loop, a fresh process); reported beside issue 11's, which must keep holding.
TARGETS_20 = {
    "panda_step_over_drake_idc": 1.0,
    "panda_step_us_20": 16.0,
    "two_link_step_us": 8.0,
    "chain48_step_us_20": 500.0,
    "paced_step_ratio": 2.0,
    "panda_jump_ratio": 1.5,
    "import_s": 0.3,
    "first_torque_warm_s": 1.0,
}

#: Peers of the step (:mod:`peers`) and what the printed table calls them.
PEER_LABELS = {
    "crba_gravity_eigh": "CRBA+g+eigh",
    "computed_torque": "CT (q̇)",
    "pd_gravity": "PD+g (q̇)",
    "drake_idc": "Drake IDC (q̇)",
    "drake_mass_gravity_eigh": "Drake M+g+eigh",
}


def serial_chain(n: int, seed: int = 0) -> PinocchioModel:
    """A fixed-base chain of n revolute joints with axes cycling x, y, z, 0.1 m links and
    random masses (0.5–2 kg) and inertias, as a :class:`PinocchioModel`."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    parent = 0
    joints = (pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)
    for i in range(n):
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1 if i else 0.0]))
        jid = model.addJoint(parent, joints[i % 3](), placement, f"joint{i + 1}")
        inertia = pin.Inertia(
            rng.uniform(0.5, 2.0), np.array([0.0, 0.0, 0.05]), np.diag(rng.uniform(0.01, 0.05, 3))
        )
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent = jid
    return PinocchioModel(model, np.zeros((n, n)), np.eye(n), LoadInfo(f"chain{n}", None))


#: Rounds of each timing; a figure is the best round's median (timeit's convention).
ROUNDS = 5


def timings(funcs: dict, repeat: int, block: int = 25) -> dict[str, list[float]]:
    """Single-call timings in µs, in blocks: each round calls every function ``block`` times
    in a row (a control loop calls its step back to back, with warm caches), and the rounds
    interleave the functions so that drift in the machine's load hits all of them alike."""
    out: dict[str, list[float]] = {k: [] for k in funcs}
    for f in funcs.values():
        f()
    for _ in range(max(1, repeat // block)):
        for k, f in funcs.items():
            times = out[k]
            for _ in range(block):
                t = time.perf_counter()
                f()
                times.append((time.perf_counter() - t) * 1e6)
    return out


def p99(xs: list[float]) -> float:
    return float(np.percentile(xs, 99))


def step_functions(model, drake: bool = False) -> tuple[dict, bool]:
    """The timed functions of one robot (floor, fast evaluation, numpy path, step(), the
    peers of :mod:`peers` (Drake's with ``drake``) and, with a kinematic tree, the two routes
    to ∂M/∂q; the reference separately) and ``compiled``."""
    n = model.nv
    rng = np.random.default_rng(1)
    center = model.neutral()
    traj = SinusoidTrajectory(center, 0.3, 0.25, phase=np.linspace(0, np.pi, n))
    ctrl = ISSTrackingController(model, traj, kappa=5.0)
    q0 = center + rng.uniform(-0.3, 0.3, n)
    x_p = ctrl.reset(0.0, q0, p_hat0=rng.uniform(-0.2, 0.2, n))
    qs = [q0 + rng.uniform(-0.2, 0.2, n) for _ in range(256)]
    base = model.base if hasattr(model, "base") else model
    m, d, eye = base.model, base.data, np.eye(n)
    k = [0]

    def next_q():
        k[0] = (k[0] + 1) % len(qs)
        return qs[k[0]]

    def floor():
        q = next_q()
        M = pin.crba(m, d, q)
        pin.computeGeneralizedGravity(m, d, q)
        for j in range(n):
            pin.computeCoriolisMatrix(m, d, q, eye[j])
        np.linalg.eigh(M)

    def evaluation():
        q = next_q() + 1e-12 * k[0]  # a configuration not in the geometry cache
        ctrl.flow_margin(0.0, q, x_p)
        ctrl.evaluate(0.0, q, x_p)

    def numpy_path():
        _kernels.AVAILABLE = False
        try:
            evaluation()
        finally:
            _kernels.AVAILABLE = compiled

    def reference():  # the plain forms, called directly on the model's terms without numba
        _kernels.AVAILABLE = False
        try:
            q = next_q()
            tm = model.terms(q)
            lam, U, Ut, T, T_inv, dT_inv = momentum_factors(tm.M, tm.dM)
            g = MomentumGeometry(tm, T, T_inv, dT_inv, lam, U, None, Ut)
            phi = ctrl.phi
            ctrl.observer.flow_margin_plain(g, x_p + phi * q, phi)
            ctrl.law.plain(g, q, x_p, phi, traj.evaluate(0.0))
        finally:
            _kernels.AVAILABLE = compiled

    compiled = _kernels.compiled()
    ctrl_s = ISSTrackingController(model, traj, kappa=5.0)
    ctrl_s.reset(0.0, q0, p_hat0=np.zeros(n))
    # measured q(t) = q0 + 0.01 sin(2πt) at 1 kHz, formed before the timing (period 1000)
    measured = [q0 + 0.01 * np.sin(2 * np.pi * j / 1000) for j in range(1000)]
    clock = [0]

    def step():
        clock[0] += 1
        ctrl_s.step(1e-3 * clock[0], measured[clock[0] % 1000])

    # the same samples with one jump due at each: φ lowered by κ before the step, x_p raised
    # by κ q so that p̂ at the coming q is unchanged (the jump map (19) undone)
    ctrl_j = ISSTrackingController(model, traj, kappa=5.0)
    ctrl_j.reset(0.0, q0, p_hat0=np.zeros(n))
    clock_j, jumped = [0], [0, 0]

    def step_jump():
        clock_j[0] += 1
        q = measured[clock_j[0] % 1000]
        obs = ctrl_j.observer
        if obs.phi >= 2.0 * obs.kappa:
            obs.set_state(x_p=obs.x_p + obs.kappa * q, phi=obs.phi - obs.kappa)
        ctrl_j.step(1e-3 * clock_j[0], q)
        jumped[0] += ctrl_j.last.jumps > 0
        jumped[1] += 1

    # the step without numba (the plain path; set up with the kernels off)
    _kernels.AVAILABLE = False
    try:
        ctrl_n = ISSTrackingController(model, traj, kappa=5.0)
        ctrl_n.reset(0.0, q0, p_hat0=np.zeros(n))
    finally:
        _kernels.AVAILABLE = compiled
    clock_n = [0]

    def step_numpy():
        clock_n[0] += 1
        _kernels.AVAILABLE = False
        try:
            ctrl_n.step(1e-3 * clock_n[0], measured[clock_n[0] % 1000])
        finally:
            _kernels.AVAILABLE = compiled

    tree = getattr(base, "tree", None)

    def coriolis():
        q = next_q()
        for j in range(n):
            pin.computeCoriolisMatrix(m, d, q, eye[j])

    def kinematics():
        tree.mass_terms(next_q())

    funcs = {"floor": floor, "evaluation": evaluation, "numpy_path": numpy_path, "step": step,
             "step_jump": step_jump, "step_numpy": step_numpy}  # fmt: skip
    if tree is not None and compiled:
        funcs.update(coriolis=coriolis, kinematics=kinematics)
    # the peers' samples: the same measured q(t), its exact velocity, the reference at t
    velocity = [0.02 * np.pi * np.cos(2 * np.pi * j / 1000) * np.ones(n) for j in range(1000)]
    samples = [
        (measured[j], velocity[j], *(np.array(x) for x in traj.evaluate(1e-3 * j)))
        for j in range(1000)
    ]
    funcs.update(pinocchio_peers(m, samples))
    info: dict = {}
    if drake:
        drake_funcs, info = drake_peers(model, samples)
        funcs.update(drake_funcs)
    return {"calls": funcs, "reference": {"reference": reference}, "drake": info,
            "jumped": jumped}, compiled  # fmt: skip


def step_cases(robots: list, repeat: int) -> list[dict]:
    """Floor, fast evaluation, reference evaluation and step() of each robot, in µs.

    The rounds go over all robots in turn (round 1 of every robot, then round 2, …), so that
    each robot's rounds are spread over the whole benchmark and a slow minute of the shared
    machine hits one round, not a whole robot; a figure is the best round's median."""
    cases = []
    for name, model in robots:
        funcs, compiled = step_functions(model, drake=name == "panda")
        reps = max(200, repeat // max(1, model.nv // 6) ** 2)
        cases.append((name, model.nv, funcs, compiled, reps, []))
        timings(funcs["calls"], 50)  # warm
    for _ in range(ROUNDS):
        for *_, funcs, _, reps, rounds in cases:
            r = timings(funcs["calls"], max(100, reps // ROUNDS))
            r.update(timings(funcs["reference"], max(10, reps // 10 // ROUNDS)))
            rounds.append(r)
    rows = []
    for name, n, funcs, compiled, reps, rounds in cases:
        med = {k: min(statistics.median(r[k]) for r in rounds) for k in rounds[0]}
        fl = med["floor"]
        row = {"robot": name, "n": n, "repeat": reps, "floor_us": fl, "compiled": compiled}
        for key in ("evaluation", "numpy_path", "reference", "step"):
            row[f"{key}_us"] = med[key]
            row[f"{key}_p99_us"] = p99([x for r in rounds for x in r[key]])
            row[f"{key}_ratio"] = med[key] / fl
        row["step_jump_us"], row["step_numpy_us"] = med["step_jump"], med["step_numpy"]
        row["jump_ratio"] = med["step_jump"] / med["step"]
        row["jumped_share"] = funcs["jumped"][0] / max(1, funcs["jumped"][1])
        if "kinematics" in med:  # ∂M/∂q: the n Coriolis calls of the floor, and the kernel
            row["coriolis_us"], row["kinematics_us"] = med["coriolis"], med["kinematics"]
        row["peers"] = {
            k: {"us": med[k], "over_step": med[k] / med["step"], "step_over": med["step"] / med[k]}
            for k in PEER_LABELS
            if k in med
        }
        if funcs["drake"]:
            row["drake"] = funcs["drake"]
        rows.append(row)
    return rows


def paced_case(model, blocks: int, block: int) -> dict:
    """The Panda's step and the computed-torque peer paced at 1 kHz against a tight loop."""
    funcs = step_functions(model)[0]["calls"]
    chosen = {"step": funcs["step"], "computed_torque": funcs["computed_torque"]}
    for f in chosen.values():  # warm
        for _ in range(50):
            f()
    return paced_against_tight(chosen, blocks, block)


def paper_case(runs: int) -> dict:
    walls, solves, records, metas = [], [], [], None
    for _ in range(runs):
        t = time.perf_counter()
        res = run_paper(kappa=5.0)
        walls.append(time.perf_counter() - t)
        solves.append(res.meta["wall_time"])
        records.append(res.meta["record_time"])
        metas = res.meta
    best = int(np.argmin(walls))  # the fastest run (slower ones met other processes)
    total = walls[best]
    return {
        "total_s": total,
        "solve_s": solves[best],
        "record_s": records[best],
        "record_share": records[best] / total,
        "n_rhs": metas["n_rhs"],
        "n_steps": metas["n_steps"],
        "n_jumps": len(metas.get("iss_bound", [])) and None,
    }


def panda_case(runs: int) -> dict:
    model = load_robot("panda")
    n = model.nv
    traj = SinusoidTrajectory(model.neutral(), 0.3, 0.25, phase=np.linspace(0, np.pi, n))
    walls, meta = [], None
    for _ in range(runs):
        ctrl = ISSTrackingController(model, traj, kappa=5.0)
        t = time.perf_counter()
        res = simulate(ctrl, q0=traj.evaluate(0.0)[0] + 0.1, p0=np.zeros(n), t_span=(0.0, 10.0))
        walls.append(time.perf_counter() - t)
        meta = res.meta
    return {
        "total_s": min(walls),
        "record_s": meta["record_time"],
        "n_rhs": meta["n_rhs"],
        "n_steps": meta["n_steps"],
    }


def environment() -> dict:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "load_average": list(os.getloadavg()),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pinocchio": pin.__version__,
        "isstrack_pin": isstrack_pin.__version__,
    }


def print_table(rows: list[dict], paper: dict, panda: dict, env: dict) -> None:
    print(f"{env['date']}  {env['cpu']} ({env['cores']} cores), load {env['load_average'][0]:.1f}")
    print(
        f"{'robot':8s} {'n':>3s} {'floor µs':>9s} {'eval µs':>9s} {'p99':>8s} {'ratio':>6s} "
        f"{'numpy µs':>9s} {'ratio':>6s} {'plain µs':>9s} {'ratio':>6s} "
        f"{'step µs':>9s} {'ratio':>6s}"
    )
    for r in rows:
        print(
            f"{r['robot']:8s} {r['n']:3d} {r['floor_us']:9.1f} {r['evaluation_us']:9.1f} "
            f"{r['evaluation_p99_us']:8.1f} {r['evaluation_ratio']:6.2f} {r['numpy_path_us']:9.1f} "
            f"{r['numpy_path_ratio']:6.2f} {r['reference_us']:9.1f} {r['reference_ratio']:6.2f} "
            f"{r['step_us']:9.1f} {r['step_ratio']:6.2f}"
        )
    kind = "numba kernels" if rows[0]["compiled"] else "numpy (numba not installed)"
    print(
        f"eval: the library's evaluation ({kind}); numpy: the same without numba; plain: the "
        "plain forms called directly"
    )
    kin = [r for r in rows if "kinematics_us" in r]
    if kin:
        print(
            "∂M/∂q, n Coriolis calls (in the floor) → the library's kinematics pass, µs: "
            + ", ".join(
                f"{r['robot']} {r['coriolis_us']:.1f} → {r['kinematics_us']:.1f}" for r in kin
            )
        )
    print(
        f"paper scenario (κ = 5, 20 s, rtol 1e-6): {paper['total_s']:.3f} s total, solve "
        f"{paper['solve_s']:.3f} s, recording {paper['record_s']:.3f} s "
        f"({100 * paper['record_share']:.0f} %), {paper['n_rhs']} rhs evaluations, "
        f"{paper['n_steps']} steps"
    )
    print(
        f"Panda 10 s tracking run: {panda['total_s']:.3f} s, {panda['n_rhs']} rhs evaluations, "
        f"{panda['n_steps']} steps"
    )


def print_peers(rows: list[dict]) -> None:
    """The library's step beside its peers, each as µs and ÷ the step (issue 20)."""
    keys = [k for k in PEER_LABELS if any(k in r["peers"] for r in rows)]
    print("\nthe step and its peers, µs (÷ library step); (q̇): the peer needs the velocity")
    head = " ".join(f"{PEER_LABELS[k]:>20s}" for k in keys)
    print(f"{'robot':8s} {'n':>3s} {'step':>8s} {head}")
    for r in rows:
        cells = []
        for k in keys:
            p = r["peers"].get(k)
            cells.append(f"{p['us']:9.1f} ({p['over_step']:5.2f})".rjust(20) if p else " " * 20)
        print(f"{r['robot']:8s} {r['n']:3d} {r['step_us']:8.1f} " + " ".join(cells))
    print(
        "a sample with a jump, µs (÷ step; share of the timed samples that jumped); the step "
        "without numba, µs: "
        + ", ".join(
            f"{r['robot']} {r['step_jump_us']:.1f} ({r['jump_ratio']:.2f}; "
            f"{r['jumped_share']:.2f}), {r['step_numpy_us']:.1f}"
            for r in rows
        )
    )
    for r in rows:
        if "drake" in r:
            d = r["drake"]
            if d.get("timed"):
                print(
                    f"Drake {d['drake']} on {r['robot']}: M and gravity equal Pinocchio's to "
                    f"{d['agreement']:.1e} (≤ {d['tolerance']:g}, Pinocchio's joint order); "
                    "its controller's torque equals the computed-torque law + D₀q̇ to "
                    f"{d['idc_vs_computed_torque']:.1e}"
                )
            else:
                print(f"Drake on {r['robot']}: not timed: {d['reason']}")


def print_paced(paced: dict) -> None:
    print("\nPanda paced at 1 kHz (sleeping until each deadline) against a tight loop, µs:")
    for k, v in paced.items():
        print(
            f"  {k:16s} paced {v['paced_us']:8.1f}  tight {v['tight_us']:8.1f}  "
            f"ratio {v['ratio']:5.2f}  ({v['calls']} calls each)"
        )


def print_fresh(fresh: dict) -> None:
    imp, warm = fresh["import"], fresh["first_torque_warm"]
    print(f"\nfresh processes (fastest / median of {fresh['runs']}), s:")
    print(
        f"  import isstrack_pin: {imp['import_s_min']:.3f} / {imp['import_s_median']:.3f} in the "
        f"process ({imp['process_s_min']:.3f} s spawn to exit; bare python "
        f"{fresh['bare_python_s']:.3f} s; Pinocchio imported: {imp['pinocchio_loaded']}, "
        f"numba: {imp['numba_loaded']})"
    )
    phases = ("import_s", "load_robot_s", "controller_s", "reset_s", "first_step_s")
    print(
        "  warm cache, panda: "
        + ", ".join(f"{k[:-2]} {warm[k + '_min']:.3f}" for k in phases)
        + f"; first torque {warm['first_torque_s_min']:.3f} / "
        f"{warm['first_torque_s_median']:.3f} after the spawn"
    )
    cold = fresh.get("first_torque_cold")
    if cold:
        print(
            "  empty numba cache (first use after installing): "
            + ", ".join(f"{k[:-2]} {cold[k]:.2f}" for k in phases)
            + f"; first torque {cold['first_torque_s']:.1f} after the spawn; "
            f"announced: {cold['announced']}"
        )
    else:
        print("  empty numba cache: not measured (--quick or --no-cold)")


def growth_plot(rows: list[dict], path: Path) -> float:
    """Log-log plot of the evaluation and the floor against n; returns the fitted slope."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    ns = np.array([r["n"] for r in rows], dtype=float)
    ev = np.array([r["evaluation_us"] for r in rows])
    fl = np.array([r["floor_us"] for r in rows])
    big = ns >= 7
    slope = float(np.polyfit(np.log(ns[big]), np.log(ev[big]), 1)[0])
    fig, ax = plt.subplots(figsize=(4.2, 3.0), dpi=110)
    order = np.argsort(ns)
    ax.loglog(ns[order], ev[order], "o-", label=f"evaluation (slope {slope:.2f})")
    ax.loglog(ns[order], fl[order], "s--", label="floor (Pinocchio + eigh)")
    guide = ns[order][ns[order] >= 12]
    ax.loglog(guide, ev[order][-1] * (guide / guide[-1]) ** 4, ":", color="gray", label="∝ n⁴")
    ax.set_xticks(sorted(set(ns.astype(int))))
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("degrees of freedom n")
    ax.set_ylabel("time per call [µs]")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return slope


def verdicts(checks: dict, targets: dict) -> dict:
    """{name: value, target, met} for each measured figure against its upper bound."""
    return {
        k: {"value": v, "target": targets[k], "met": v <= targets[k]} for k, v in checks.items()
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    parser.add_argument("--out", default="benchmarks/results.json", help="JSON output path")
    parser.add_argument("--plot", default="docs/step_time_vs_n.png", help="log-log plot path")
    parser.add_argument(
        "--no-cold", action="store_true", help="skip the first use on an empty numba cache"
    )
    args = parser.parse_args()
    repeat, runs = (200, 1) if args.quick else (3000, 5)
    paced_blocks, paced_block = (2, 50) if args.quick else (40, 50)
    robots = [
        ("2-link", paper_model("urdf")),
        ("ur5", load_robot("ur5")),
        ("panda", load_robot("panda")),
        ("chain12", serial_chain(12)),
        ("chain24", serial_chain(24)),
        ("chain48", serial_chain(48)),
    ]
    # the whole runs first, as in a fresh process (after one unmeasured run), then the calls
    run_paper(kappa=5.0)
    paper = paper_case(runs)
    panda = panda_case(max(1, runs - 2))
    rows = step_cases(robots, repeat)
    paced = paced_case(robots[2][1], paced_blocks, paced_block)
    fresh = fresh_process_times(max(1, runs), cold=not (args.quick or args.no_cold))
    env = environment()
    slope = growth_plot(rows, Path(args.plot))
    print_table(rows, paper, panda, env)
    print(f"evaluation time grows as n^{slope:.2f} from n = 7 to 48 ({args.plot})")
    print_peers(rows)
    by = {r["robot"]: r for r in rows}
    # the paced median against the step table's too (a tight block can meet a slow phase of
    # the host: paced.py); the target takes the larger ratio
    paced["step"]["over_table_step"] = paced["step"]["paced_us"] / by["panda"]["step_us"]
    print_paced(paced)
    print(f"  step             paced ÷ the step table's median {by['panda']['step_us']:.1f}: "
          f"{paced['step']['over_table_step']:.2f}")  # fmt: skip
    print_fresh(fresh)
    checks = {
        "panda_eval_ratio": by["panda"]["evaluation_ratio"],
        "panda_eval_us": by["panda"]["evaluation_us"],
        "two_link_eval_us": by["2-link"]["evaluation_us"],
        "two_link_eval_ratio": by["2-link"]["evaluation_ratio"],
        "chain48_ratio": by["chain48"]["evaluation_ratio"],
        "chain48_us": by["chain48"]["evaluation_us"],
        "chain48_step_ratio": by["chain48"]["step_ratio"],
        "chain48_step_us": by["chain48"]["step_us"],
        "paper_s": paper["total_s"],
        "paper_record_share": paper["record_share"],
        "panda_run_s": panda["total_s"],
        "panda_step_ratio": by["panda"]["step_ratio"],
        "panda_step_us": by["panda"]["step_us"],
        "two_link_step_ratio": by["2-link"]["step_ratio"],
    }
    verdict = verdicts(checks, TARGETS)
    checks_20 = {
        "panda_step_us_20": by["panda"]["step_us"],
        "two_link_step_us": by["2-link"]["step_us"],
        "chain48_step_us_20": by["chain48"]["step_us"],
        "paced_step_ratio": max(paced["step"]["ratio"], paced["step"]["over_table_step"]),
        "panda_jump_ratio": by["panda"]["jump_ratio"],
        "import_s": fresh["import"]["import_s_min"],
        "first_torque_warm_s": fresh["first_torque_warm"]["first_torque_s_min"],
    }
    if "drake_idc" in by["panda"]["peers"]:
        checks_20["panda_step_over_drake_idc"] = by["panda"]["peers"]["drake_idc"]["step_over"]
    verdict_20 = verdicts(checks_20, TARGETS_20)
    for title, table in (("issue 11", verdict), ("issue 20", verdict_20)):
        print(f"targets of {title}:")
        for k, v in table.items():
            met = "met" if v["met"] else "NOT met"
            print(f"  {k:26s} {v['value']:10.3f}  target ≤ {v['target']:<8g} {met}")
    record = {
        "environment": env,
        "robots": rows,
        "paper": paper,
        "panda_run": panda,
        "growth_slope": slope,
        "paced": paced,
        "fresh_process": fresh,
        "targets": verdict,
        "targets_20": verdict_20,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
