"""Cost of one full controller step on Panda (model terms, geometry, observer, control law,
flow check) against the cost of the Pinocchio calls alone.

    python benchmarks/bench_step.py [--robot panda] [--repeat 2000]

Timing on shared machines is noisy: medians over many repetitions, ratios in one process.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

from isstrack_pin import load_robot, momentum_geometry
from isstrack_pin.controller import ISSTrackingController
from isstrack_pin.trajectories import SinusoidTrajectory


def median_us(func, repeat: int, inner: int = 20) -> float:
    func()
    samples = []
    for _ in range(repeat // inner):
        t = time.perf_counter()
        for _ in range(inner):
            func()
        samples.append((time.perf_counter() - t) / inner * 1e6)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--repeat", type=int, default=4000)
    args = parser.parse_args()

    robot = load_robot(args.robot)
    n = robot.nv
    rng = np.random.default_rng(0)
    q = robot.neutral() + rng.uniform(-0.3, 0.3, n)
    ctrl = ISSTrackingController(robot, SinusoidTrajectory(robot.neutral(), 0.3, 0.25), kappa=5.0)
    x_p = ctrl.reset(0.0, q, p_hat0=rng.uniform(-0.2, 0.2, n))
    m, d, eye = robot.model, robot.data, np.eye(n)

    def pinocchio_only():
        pin.crba(m, d, q)
        pin.computeGeneralizedGravity(m, d, q)
        for k in range(n):
            pin.computeCoriolisMatrix(m, d, q, eye[k])

    qs = [q + 1e-9 * k for k in range(64)]  # distinct q each call: defeat the geometry cache
    counter = [0]

    def full_step():
        counter[0] += 1
        qk = qs[counter[0] % 64]
        ctrl.flow_margin(0.01, qk, x_p)
        ctrl.output(0.01, qk, x_p)

    rows = {
        "pinocchio calls (crba + gravity + n coriolis)": median_us(pinocchio_only, args.repeat),
        "model terms (RobotModel.terms)": median_us(lambda: robot.terms(q), args.repeat),
        "terms + momentum geometry": median_us(lambda: momentum_geometry(robot, q), args.repeat),
        "full step (geometry, flow check, control law, observer)": median_us(
            full_step, args.repeat
        ),
    }
    base = rows["pinocchio calls (crba + gravity + n coriolis)"]
    print(f"{args.robot}: n = {n}, median over {args.repeat} calls")
    for name, us in rows.items():
        print(f"  {name:58s} {us:8.1f} µs  ({us / base:4.2f}× pinocchio)")


if __name__ == "__main__":
    main()
