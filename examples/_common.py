"""Shared by the per-robot examples: track a sinusoid from off the trajectory and save outputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from isstrack_pin import ISSTrackingController, RobotModel, SinusoidTrajectory, simulate


def track(
    model: RobotModel, center: np.ndarray, name: str, *, kappa: float = 5.0, t_end: float = 10.0
):
    """Track q_d = center + 0.3 sin(2π·0.25 t + phase_i), starting 0.2 rad off, p̂(0) = 0."""
    ref = SinusoidTrajectory(
        center, amplitude=0.3, frequency=0.25, phase=np.linspace(0, np.pi, model.nv)
    )
    ctrl = ISSTrackingController(model, ref, alpha=0.1, K_p=6.0, K_d=10.0, kappa=kappa)
    res = simulate(
        ctrl,
        q0=ref.evaluate(0.0)[0] + 0.2,
        p0=np.zeros(model.nv),
        t_span=(0.0, t_end),
        progress=True,
    )
    print(f"{name}: ‖q_e‖ {res.qe_norm[0]:.3f} → {res.qe_norm[-1]:.2e} rad")
    jumps = f"{res.n_jumps} observer jump" + ("" if res.n_jumps == 1 else "s")
    print(f"  W {res.W[0]:.3g} → {res.W[-1]:.2e}, {jumps}")
    out = Path("example-output") / name
    out.mkdir(parents=True, exist_ok=True)
    res.to_csv(out / "trajectory.csv")
    try:
        from isstrack_pin.plots.figures import plot_tracking, save_figure

        save_figure(plot_tracking(res), out / "tracking.png")
    except ImportError:
        pass
    from isstrack_pin.visualization import export_html

    export_html(res, model, out / "animation.html")
    print(f"  wrote {out}/")
    return res
