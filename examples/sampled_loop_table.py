"""The README's "On a real robot" table: steady ‖q_e‖ of the sampled loop (issue 10).

The 2-link arm of section 5.1 (κ = 1, q(0) = 0, p0(0) = (−1, 2), p̂(0) = 0; largest ‖q_e‖ over
8–10 s) and the Panda (κ = 5, a 0.3 rad, 0.25 Hz sinusoid, started on it with p̂(0) = p(0), so
that only the loop's own errors remain; largest ‖q_e‖ over 2–4 s), at 500 Hz, 1 kHz and
2 kHz, with an ideal encoder, a 2²⁰-count encoder, white noise σ = 1e-4 rad, and a one-sample
delay (uncompensated, and known to
the controller through ``measurement_delay=1``). The plant is the model integrated
by RK4 between samples with the torque held (simulate_sampled). Also the continuous loop.

    python examples/sampled_loop_table.py [--out table.md]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from isstrack_pin import (
    ISSTrackingController,
    PaperTrajectory,
    SinusoidTrajectory,
    load_robot,
    momentum_geometry,
    reparametrize,
    simulate,
    simulate_sampled,
)
from isstrack_pin.models import PAPER_P

RATES = (500.0, 1000.0, 2000.0)
#: column: (simulate_sampled options, controller options)
CONDITIONS = {
    "ideal": ({}, {}),
    "2²⁰ counts": ({"encoder_counts": 2**20}, {}),
    "σ = 1e-4 rad": ({"noise_std": 1e-4}, {}),
    "1-sample delay": ({"delay": 1}, {}),
    "1-sample delay (compensated)": ({"delay": 1}, {"measurement_delay": 1}),
}


def scenario(name: str):
    """(model, trajectory, κ, q0, p0, t_end, window start)."""
    if name == "2-link":
        model = reparametrize(load_robot("two_link_vertical", gravity=9.8), PAPER_P)
        return model, PaperTrajectory(), 1.0, np.zeros(2), np.array([-1.0, 2.0]), 10.0, 8.0
    model = load_robot("panda")
    qc = model.neutral()
    qc[3] = -2.0
    ref = SinusoidTrajectory(qc, 0.3, 0.25, phase=np.linspace(0, np.pi, model.nv))
    qd, qd_dot, _ = ref.evaluate(0.0)
    p0 = model.mass_matrix(qd) @ qd_dot  # on the reference, p̂(0) = p(0): only the loop's own
    return model, ref, 5.0, qd, p0, 4.0, 2.0  # errors (sampling, counts, noise, delay) remain


def steady_error(name: str, rate: float | None, options: dict, ctrl_options: dict) -> float:
    model, ref, kappa, q0, p0, t_end, t_win = scenario(name)
    ctrl = ISSTrackingController(model, ref, kappa=kappa, **ctrl_options)
    p_hat0 = np.zeros(model.nv) if name == "2-link" else momentum_geometry(model, q0).T @ p0
    common = dict(q0=q0, p0=p0, t_span=(0.0, t_end), controller_init={"p_hat0": p_hat0})
    if rate is None:
        res = simulate(ctrl, sample_rate=100.0, **common)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = simulate_sampled(ctrl, rate=rate, record_rate=100.0, **common, **options)
    return float(res.qe_norm[res.t >= t_win - 1e-9].max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=None, help="also write the markdown table here")
    ap.add_argument("--robots", default="2-link,Panda")
    ap.add_argument("--columns", default=",".join(CONDITIONS), help="comma-separated columns")
    args = ap.parse_args()
    columns = {k: CONDITIONS[k] for k in args.columns.split(",")}
    lines = [
        "| robot | rate | " + " | ".join(columns) + " |",
        "|---|---|" + "---|" * len(columns),
    ]
    for name in args.robots.split(","):
        start = time.perf_counter()
        cont = steady_error(name, None, {}, {})
        lines.append(f"| {name} | continuous | {cont:.2e} |" + " |" * (len(columns) - 1))
        for rate in RATES:
            cells = [f"{steady_error(name, rate, o, c):.2e}" for o, c in columns.values()]
            lines.append(f"| {name} | {rate:g} Hz | " + " | ".join(cells) + " |")
            print(lines[-1], flush=True)
        print(f"# {name}: {time.perf_counter() - start:.0f} s", flush=True)
    table = "\n".join(lines)
    print(table)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(table + "\n")


if __name__ == "__main__":
    main()
