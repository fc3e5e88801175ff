"""Franka Panda: the hand frame on a 10 cm circle at 0.2 Hz, through inverse kinematics.

The issue-21 scenario: ``panda_hand`` follows a horizontal circle of radius 0.1 m, one turn
in 5 s, starting 0.1 rad off the reference on every joint with p̂(0) = 0. The reference
q_d(t) is :class:`~isstrack_pin.TaskSpaceTrajectory` (closed-loop IK on Pinocchio's frame
Jacobian, a null-space posture term for the seventh joint). The script runs the continuous
loop and the sampled loop at 1 kHz (RK4 plant, torque held), prints the IK residual along the
path and the steady task-space error of the hand (largest ‖p_d − p‖ over the last 5 s), and
draws the hand's path and that error into ``circle_tracking.png``.

    python examples/track_circle.py [OUT_DIR]        # default example-output/circle
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from isstrack_pin import (
    CirclePath,
    ISSTrackingController,
    TaskSpaceTrajectory,
    check_reference,
    load_robot,
    simulate,
    simulate_sampled,
)

FRAME, RADIUS, PERIOD, T_END, STEADY = "panda_hand", 0.1, 5.0, 15.0, 5.0

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("example-output") / "circle"
out.mkdir(parents=True, exist_ok=True)
robot = load_robot("panda")
q_start = robot.neutral()
q_start[3] = -2.0  # elbow bent, away from the joint-4 limit
p_start = robot.frame_position(q_start, FRAME)
path = CirclePath(p_start - np.array([RADIUS, 0.0, 0.0]), RADIUS, PERIOD)
tic = time.perf_counter()
ref = TaskSpaceTrajectory(robot, FRAME, path, (0.0, T_END + 0.5), q_start=q_start)
print(f"IK solved on [0, {T_END + 0.5:g}] s in {time.perf_counter() - tic:.2f} s")

grid = np.arange(0.0, T_END, 1e-3)
residual = max(np.linalg.norm(ref.task_error(ref.evaluate(t)[0], t)) for t in grid)
print(f"IK residual along the path (1 ms grid): {residual:.2e} m")
check = check_reference(robot, ref, (0.0, T_END), sample_period=1e-3)
print("check_reference:", "it can be tracked" if check.ok else check.lines())

q0 = ref.evaluate(0.0)[0] + 0.1  # 0.1 rad off on every joint
p0 = np.zeros(robot.nv)  # at rest; p̂(0) = 0 is the controller's default


def task_errors(res) -> np.ndarray:
    return np.array(
        [np.linalg.norm(ref.task_error(q, t)) for t, q in zip(res.t, res.q, strict=True)]
    )


runs = {}
for label, run in (
    ("continuous", lambda c: simulate(c, q0=q0, p0=p0, t_span=(0.0, T_END), progress=True)),
    (
        "sampled 1 kHz",
        lambda c: simulate_sampled(c, q0=q0, p0=p0, t_span=(0.0, T_END), rate=1000.0),
    ),
):
    ctrl = ISSTrackingController(robot, ref, alpha=0.1, K_p=6.0, K_d=10.0, kappa=5.0)
    tic = time.perf_counter()
    res = run(ctrl)
    e_x = task_errors(res)
    steady = float(e_x[res.t >= T_END - STEADY].max())
    runs[label] = (res, e_x)
    print(
        f"{label}: ‖p_d − p‖ {e_x[0] * 1e3:.1f} mm at t = 0, steady (last {STEADY:g} s) "
        f"{steady * 1e3:.4f} mm; ‖q_e‖ final {res.qe_norm[-1]:.2e} rad "
        f"({time.perf_counter() - tic:.1f} s)"
    )

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    sys.exit("matplotlib is needed for the figure: pip install 'isstrack_pin[plot]'")

fig, (ax_p, ax_e) = plt.subplots(1, 2, figsize=(11, 4.4), layout="constrained")
res, _ = runs["continuous"]
P = np.array([robot.frame_position(q, FRAME) for q in res.q])
D = path.positions(np.linspace(0, PERIOD, 200))
ax_p.plot(D[:, 0], D[:, 1], "k--", lw=1.5, label="desired path $p_d$")
ax_p.plot(P[:, 0], P[:, 1], color="C0", lw=1, label="hand (continuous loop)")
ax_p.plot(*P[0, :2], "o", color="C3", label="start, 0.1 rad off")
ax_p.set(xlabel="x [m]", ylabel="y [m]", title=f"{FRAME}: 10 cm radius circle at 0.2 Hz")
ax_p.set_aspect("equal")
ax_p.legend(fontsize="small", loc="center")
for (label, (res, e_x)), style in zip(runs.items(), ("-", "--"), strict=True):
    ax_e.semilogy(res.t, e_x, style, label=label)
ax_e.axhline(1e-3, color="grey", lw=0.8, ls=":", label="1 mm")
ax_e.set(xlabel="t [s]", ylabel=r"$\|p_d - p\|$ [m]", title="task-space error of the hand")
ax_e.legend(fontsize="small")
fig.savefig(out / "circle_tracking.png", dpi=110)
print(f"wrote {out / 'circle_tracking.png'}")
