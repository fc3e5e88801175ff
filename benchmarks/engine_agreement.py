"""The same sampled loop closed through the library's model and through physics engines.

Scenario (docs/engines.md): ISSTrackingController (α = 0.1, K_p = 6, K_d = 10,
κ = 5) at 1 kHz, q_d = c + 0.3 sin(2π·0.25 t + φ_i) about a bent configuration c, starting
0.2 rad off the reference with p(0) = 0, over 0–5 s. The reference run is the Pinocchio
plant (ModelPlant, RK4, 4 sub-steps per period). For each engine plant it prints

    rel. ‖q_e‖ difference = max_t |‖q_e‖_engine(t) − ‖q_e‖_ref(t)| / max_t ‖q_e‖_ref(t)

and the largest joint difference max_t ‖q_engine(t) − q_ref(t)‖_∞.

    python benchmarks/engine_agreement.py [--robots panda ur5] [--t-end 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from isstrack_pin import (
    ISSTrackingController,
    ModelPlant,
    SinusoidTrajectory,
    load_robot,
    simulate_sampled,
)

#: bent centre configurations (away from singularities and joint limits)
CENTRES = {"panda": {3: -2.0}, "ur5": {1: -1.0, 2: 1.5}}


def scenario(name: str):
    model = load_robot(name)
    centre = model.neutral()
    for i, value in CENTRES.get(name, {}).items():
        centre[i] = value
    ref = SinusoidTrajectory(centre, 0.3, 0.25, phase=np.linspace(0, np.pi, model.nv))
    return model, ref


def run(model, ref, plant, t_end: float):
    ctrl = ISSTrackingController(model, ref, alpha=0.1, K_p=6.0, K_d=10.0, kappa=5.0)
    t = time.perf_counter()
    res = simulate_sampled(
        ctrl,
        q0=ref.evaluate(0.0)[0] + 0.2,
        p0=np.zeros(model.nv),
        t_span=(0.0, t_end),
        rate=1000.0,
        plant=plant,
    )
    return res, time.perf_counter() - t


def plants(model):
    from isstrack_pin.plants.mujoco_plant import MujocoPlant

    yield "MuJoCo RK4", MujocoPlant(model, "RK4")
    yield "MuJoCo implicit", MujocoPlant(model, "implicit")
    yield "MuJoCo implicitfast", MujocoPlant(model, "implicitfast")
    yield "MuJoCo Euler", MujocoPlant(model, "Euler")
    try:
        from isstrack_pin.plants.pybullet_plant import PyBulletPlant

        yield "PyBullet (semi-implicit Euler)", PyBulletPlant(model)
    except ImportError:
        pass
    yield "Pinocchio semi-implicit Euler", ModelPlant(model, "semi-implicit-euler", 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["panda", "ur5"])
    parser.add_argument("--t-end", type=float, default=5.0)
    args = parser.parse_args()
    print("| robot | plant | rel. ‖q_e‖ difference | max ‖Δq‖∞ (rad) | final ‖q_e‖ (rad) |")
    print("| --- | --- | --- | --- | --- |")
    for name in args.robots:
        model, ref = scenario(name)
        base, _ = run(model, ref, ModelPlant(model, "rk4", 4), args.t_end)
        scale = base.qe_norm.max()
        print(f"| {name} | Pinocchio RK4 (reference) | — | — | {base.qe_norm[-1]:.3e} |")
        for label, plant in plants(model):
            with plant:
                res, _ = run(model, ref, plant, args.t_end)
            rel = np.abs(res.qe_norm - base.qe_norm).max() / scale
            dq = np.abs(res.q - base.q).max()
            print(f"| {name} | {label} | {rel:.2e} | {dq:.2e} | {res.qe_norm[-1]:.3e} |")


if __name__ == "__main__":
    main()
