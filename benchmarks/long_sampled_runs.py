"""Long runs of the sampled loop (issue 10): φ and the jump count stay bounded, no drift, flat
memory (tracemalloc). The 2-link arm of section 5 with δ = [1, 1] and noise, and the Panda.

    python benchmarks/long_sampled_runs.py [--t-end 300] [--rate 1000]

Prints one line per robot. tests/test_long_runs.py runs a shorter version in CI.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

from isstrack_pin import (
    ISSTrackingController,
    PaperTrajectory,
    SinusoidTrajectory,
    load_robot,
    reparametrize,
    simulate_sampled,
)
from isstrack_pin.models import PAPER_P


def long_run(name: str, t_end: float, rate: float) -> dict:
    """One long sampled run with δ, 1e-4 rad noise; returns the drift/memory figures."""
    if name == "two_link":
        model = reparametrize(load_robot("two_link_vertical", gravity=9.8), PAPER_P)
        ref, kappa, q0 = PaperTrajectory(), 1.0, np.zeros(2)
        p0, delta = np.array([-1.0, 2.0]), np.array([1.0, 1.0])
    else:
        model = load_robot("panda")
        qc = model.neutral()
        qc[3] = -2.0
        ref, kappa, q0 = SinusoidTrajectory(qc, 0.3, 0.25), 5.0, qc + 0.1
        p0, delta = np.zeros(model.nv), np.full(model.nv, 0.5)
    ctrl = ISSTrackingController(model, ref, kappa=kappa)
    memory: list[tuple[float, int]] = []
    tracemalloc.start()
    wall = time.perf_counter()
    res = simulate_sampled(
        ctrl,
        q0=q0,
        p0=p0,
        t_span=(0.0, t_end),
        rate=rate,
        disturbance=delta,
        noise_std=1e-4,
        record_rate=10.0,
        controller_init={"p_hat0": np.zeros(model.nv)},
        callback=lambda t, q, jumped: memory.append((t, tracemalloc.get_traced_memory()[0])),
    )
    wall = time.perf_counter() - wall
    tracemalloc.stop()
    t = res.t
    third = t_end / 3
    early = res.qe_norm[(t > third) & (t <= 2 * third)].max()
    late = res.qe_norm[t > 2 * third].max()
    mem = np.array(memory, dtype=float)
    mem_mid = np.interp(third, mem[:, 0], mem[:, 1])
    return {
        "robot": name,
        "t_end": t_end,
        "rate": rate,
        "wall_s": wall,
        "phi_at_third": float(np.interp(third, t, res.phi)),
        "phi_final": float(res.phi[-1]),
        "jumps": int(res.n_jumps),
        "jumps_after_third": int(np.sum(res.jump_times > third)),
        "qe_max_middle_third": float(early),
        "qe_max_last_third": float(late),
        "memory_growth_after_third_kB": float((mem[-1, 1] - mem_mid) / 1024),
        "recorded_rows": len(t),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--t-end", type=float, default=300.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--robots", default="two_link,panda")
    args = ap.parse_args()
    for name in args.robots.split(","):
        print(long_run(name, args.t_end, args.rate), flush=True)


if __name__ == "__main__":
    main()
