"""Wall time of one local sweep on 1 worker and on N workers (medians over repetitions,
alternating, in one process): the paper scenario with δ = [1, 1], 8 gain sets.

    python benchmarks/bench_sweep_workers.py [--workers 2] [--repeat 5] [--t-end 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from isstrack_pin.studies.sweeps.run import run_sweep
from isstrack_pin.studies.sweeps.scenario import SweepScenario

GRID = {"kappa": [1.0, 2.0, 5.0, 10.0], "kp": [6.0, 12.0]}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--t-end", type=float, default=5.0)
    args = p.parse_args()
    sc = SweepScenario("paper", disturbance=(1.0, 1.0), t_end=args.t_end)
    run_sweep(sc, grid={"kappa": [1.0]}, workers=1, progress=False)  # load the model once
    load = os.getloadavg()[0]
    times: dict[int, list[float]] = {1: [], args.workers: []}
    busy = []
    for _ in range(args.repeat):
        for w in times:
            t = time.perf_counter()
            res = run_sweep(sc, grid=GRID, workers=w, progress=False)
            times[w].append(time.perf_counter() - t)
            if w == 1:
                busy.append(sum(r["wall_time_s"] for r in res.rows))
    m1, mn = statistics.median(times[1]), statistics.median(times[args.workers])
    print(f"{len(res.rows)} runs of the paper scenario, t_end = {args.t_end:g} s, rtol 1e-6")
    print(f"1-minute load average at the start: {load:.2f} on {os.cpu_count()} cores")
    print(f"1 worker : median {m1:.2f} s  {[round(x, 2) for x in times[1]]}")
    print(
        f"{args.workers} workers: median {mn:.2f} s  {[round(x, 2) for x in times[args.workers]]}"
    )
    print(
        f"speed-up {m1 / mn:.2f}; simulation time inside the 1-worker sweep: "
        f"{statistics.median(busy):.2f} s"
    )


if __name__ == "__main__":
    main()
