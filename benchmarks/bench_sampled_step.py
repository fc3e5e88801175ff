"""Cost of ISSTrackingController.step (the second-order sampled form) against one set of
Pinocchio calls (CRBA, generalized gravity, n Coriolis matrices, one symmetric eigh), one
model evaluation (momentum_geometry) and one law evaluation (output), on Panda.

    python benchmarks/bench_sampled_step.py [--robot panda] [--repeat 20]

Every variant is timed over the same 400 recorded samples of a 1 kHz run, interleaved, and
the median over ``--repeat`` rounds is printed with its ratio to the Pinocchio calls.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import pinocchio as pin

from isstrack_pin import (
    ISSTrackingController,
    ModelPlant,
    SinusoidTrajectory,
    load_robot,
    momentum_geometry,
)
from isstrack_pin.geometry.linalg import symmetric_eigh


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    robot = load_robot(args.robot)
    m, d, n = robot.model, robot.data, robot.nv
    qc = robot.neutral()
    eye = np.eye(n)
    ref = SinusoidTrajectory(qc, 0.3, 0.25)
    plant = ModelPlant(robot)
    plant.reset(qc + 0.05, np.zeros(n))
    ctrl = ISSTrackingController(robot, ref, kappa=5.0)
    ctrl.reset(0.0, plant.q)
    qs = []
    for k in range(400):
        qs.append(plant.q)
        plant.step(ctrl.step(k * 1e-3, qs[-1]), 1e-3)

    def pinocchio_calls() -> None:
        for q in qs:
            M = pin.crba(m, d, q).copy()
            pin.computeGeneralizedGravity(m, d, q)
            for k in range(n):
                pin.computeCoriolisMatrix(m, d, q, eye[k])
            symmetric_eigh(M)

    def geometry() -> None:
        for q in qs:
            momentum_geometry(robot, q)

    x = ctrl.x_p.copy()

    def law() -> None:
        for q in qs:
            ctrl._cache_key = None  # a fresh geometry each sample, as in a loop
            ctrl.output(0.1, q, x)

    def stepper(mode: str):
        c = ISSTrackingController(robot, ref, kappa=5.0, geometry_prediction=mode)

        def run() -> None:
            c.reset(0.0, qs[0])
            for k, q in enumerate(qs):
                c.step(k * 1e-3, q)

        return run

    cases = {
        "pinocchio calls": pinocchio_calls,
        "momentum_geometry": geometry,
        "geometry + output": law,
        "step (expand)": stepper("expand"),
        "step (exact)": stepper("exact"),
        "step (sample)": stepper("sample"),
    }
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.repeat):
        for name, f in cases.items():
            t0 = time.perf_counter()
            f()
            times[name].append((time.perf_counter() - t0) / len(qs))
    base = float(np.median(times["pinocchio calls"]))
    for name, ts in times.items():
        med = float(np.median(ts))
        print(f"{name:20s} {med * 1e6:8.1f} µs  {med / base:5.2f} × Pinocchio calls")


if __name__ == "__main__":
    main()
