"""docs/saturation.md: the momentum estimate of the 2-link arm under torque limits [5, 2] N·m.

Section 5.1's scenario (κ = 1, q(0) = 0, p0(0) = (−1, 2), p̂(0) = 0, the reference (54)) in the
sampled loop at 1 kHz (RK4 plant, torque held), without limits and with the controller's
``torque_limits=[5, 2]`` (gravity alone needs about 44 N·m on the first joint at rest, so the
torque is clipped at almost every sample). Prints ‖p̂ − p‖, the velocity-estimate error
‖T p̂ − q̇‖ and ‖q_e‖, and plots ‖p̂ − p‖.

    python examples/saturation.py [--save run.npz] [--before before.npz] [--plot saturation.png]

``--before`` overlays a run saved with ``--save`` by an older version of the library (the
figure's "u_o kept" curve is this script run on main at a47e502, before u_o was suspended
while saturated).
"""

from __future__ import annotations

import argparse

import numpy as np

from isstrack_pin import (
    ISSTrackingController,
    PaperTrajectory,
    load_robot,
    momentum_geometry,
    reparametrize,
    simulate_sampled,
)
from isstrack_pin.models import PAPER_P

LIMITS = (5.0, 2.0)


def run(limits) -> dict[str, np.ndarray]:
    """The 10 s run at 1 kHz: t, ‖p̂ − p‖, ‖T p̂ − q̇‖ (T of the true q), ‖p‖, ‖q_e‖."""
    arm = reparametrize(load_robot("two_link_vertical", gravity=9.8), PAPER_P)
    ctrl = ISSTrackingController(arm, PaperTrajectory(), kappa=1.0, torque_limits=limits)
    res = simulate_sampled(
        ctrl,
        q0=np.zeros(2),
        p0=np.array([-1.0, 2.0]),
        t_span=(0.0, 10.0),
        rate=1000.0,
        torque_limits=limits,
        controller_init={"p_hat0": np.zeros(2)},
    )
    qdot_hat = [momentum_geometry(arm, q).T @ p for q, p in zip(res.q, res.p_hat, strict=True)]
    return {
        "t": res.t,
        "p_err": np.linalg.norm(res.p_hat - res.p, axis=1),
        "v_err": np.linalg.norm(np.array(qdot_hat) - res.qdot, axis=1),
        "p": np.linalg.norm(res.p, axis=1),
        "qe": res.qe_norm,
    }


def summary(name: str, r: dict[str, np.ndarray]) -> str:
    t, e = r["t"], r["p_err"]
    late = t >= 1.0
    return (
        f"{name}: max ‖p̂ − p‖ {e[t <= 1.0].max():.3g} in [0, 1] s, {e[late].max():.3g} after 1 s, "
        f"{e[-1]:.2g} at 10 s (max ‖p‖ {r['p'].max():.3g}); max ‖T p̂ − q̇‖ after 1 s "
        f"{r['v_err'][late].max():.3g} rad/s; ‖q_e(10 s)‖ {r['qe'][-1]:.3g} rad"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", help="save this version's limited run (npz)")
    ap.add_argument("--before", help="a limited run saved by an older version (npz)")
    ap.add_argument("--plot", help="PNG of ‖p̂ − p‖")
    args = ap.parse_args()
    free, limited = run(None), run(LIMITS)
    print(summary("no limits", free))
    print(summary(f"limits {list(LIMITS)}", limited))
    if args.save:
        np.savez(args.save, **limited)
    before = dict(np.load(args.before)) if args.before else None
    if before is not None:
        print(summary(f"limits {list(LIMITS)}, before (--before)", before))
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7.5, 3.8), constrained_layout=True)
        ax.semilogy(free["t"], free["p_err"], color="0.4", label="no limits")
        if before is not None:
            label = "limits [5, 2] N·m, u_o kept (before)"
            ax.semilogy(before["t"], before["p_err"], color="tab:red", label=label)
        label = "limits [5, 2] N·m, u_o suspended while clipped"
        ax.semilogy(limited["t"], limited["p_err"], color="tab:blue", label=label)
        ax.semilogy(limited["t"], limited["p"], color="0.7", ls=":", label="‖p‖ (limits)")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("‖p̂ − p‖")
        ax.set_title("2-link arm, section 5.1, sampled loop at 1 kHz, κ = 1")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="lower left", fontsize=8)
        fig.savefig(args.plot, dpi=110)
        print(f"saved {args.plot}")


if __name__ == "__main__":
    main()
