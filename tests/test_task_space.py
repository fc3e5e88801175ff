"""TaskSpaceTrajectory: the IK residual along the path, derivatives against central
differences, continuity across the solver's steps, the null-space posture term, and one clear
line for a singularity, an unreachable path or a joint limit; with near_singularity="slow",
the joint velocities within the URDF's limits near a singularity, the path time's dip and
recovery, and the same exactness of q̇_d, q̈_d (and ṡ, s̈) along the slowed path."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from isstrack_pin import PathSlowing
from isstrack_pin.exceptions import TrajectoryError
from isstrack_pin.trajectories.paths import CallablePath, CirclePath, LinePath, PosePath
from isstrack_pin.trajectories.task_space import TaskSpaceTrajectory, solve_ik

FRAME = "panda_hand"
H = 1e-5


@pytest.fixture(scope="module")
def panda(get_model):
    return get_model("panda")


@pytest.fixture(scope="module")
def q_start(panda):
    q = panda.neutral()
    q[3] = -2.0
    return q


@pytest.fixture(scope="module")
def circle(panda, q_start):
    """The done-when's circle: 10 cm radius, 0.2 Hz, through the hand's start position."""
    p0 = panda.frame_position(q_start, FRAME)
    path = CirclePath(p0 - [0.1, 0, 0], 0.1, 5.0)
    return TaskSpaceTrajectory(panda, FRAME, path, (0.0, 6.0), q_start=q_start)


def hand(panda, q):
    pin.framesForwardKinematics(panda.model, panda.data, q)
    return panda.data.oMf[panda.model.getFrameId(FRAME)]


def assert_fd(traj, times, atol_v=1e-8, atol_a=2e-7):
    for t in times:
        q_p, v_p, _ = traj.evaluate(t + H)
        q_m, v_m, _ = traj.evaluate(t - H)
        _, v, a = traj.evaluate(t)
        np.testing.assert_allclose(v, (q_p - q_m) / (2 * H), atol=atol_v, err_msg=f"t = {t}")
        np.testing.assert_allclose(a, (v_p - v_m) / (2 * H), atol=atol_a, err_msg=f"t = {t}")


def test_ik_residual_along_the_circle_below_1e_9(panda, circle):
    for t in np.linspace(0.0, 6.0, 301):
        q = circle.evaluate(float(t))[0]
        p = hand(panda, q).translation  # Pinocchio's forward kinematics, not the IK's
        assert np.linalg.norm(p - circle.path.evaluate(float(t)).position) < 1e-9, t


def test_task_velocity_and_acceleration_are_the_paths(panda, circle):
    """J q̇_d = ṗ_d and J q̈_d + J̇ q̇_d = p̈_d, with J and J̇ from Pinocchio directly."""
    fid = panda.model.getFrameId(FRAME)
    for t in (0.4, 2.2, 5.1):
        q, v, a = circle.evaluate(t)
        x = circle.path.evaluate(t)
        pin.forwardKinematics(panda.model, panda.data, q, v, a)
        acc = pin.getFrameClassicalAcceleration(
            panda.model, panda.data, fid, pin.LOCAL_WORLD_ALIGNED
        )
        vel = pin.getFrameVelocity(panda.model, panda.data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(vel.linear, x.velocity, atol=1e-10)
        np.testing.assert_allclose(acc.linear, x.acceleration, atol=1e-9)


def test_derivatives_match_central_differences(circle):
    assert_fd(circle, [0.0 + 2 * H, 0.77, 2.5, 3.9, 5.99])


def test_continuous_across_the_solver_steps(circle):
    steps = circle._sol.ts[1:-1]
    assert len(steps) > 5
    for tb in steps[:: max(1, len(steps) // 6)]:
        before, after = circle.evaluate(tb - 1e-10), circle.evaluate(tb + 1e-10)
        for x, y in zip(before, after, strict=True):
            np.testing.assert_allclose(x, y, atol=1e-8)


def test_posture_term_acts_in_the_null_space_only(panda, q_start):
    p0 = panda.frame_position(q_start, FRAME)
    path = CirclePath(p0 - [0.1, 0, 0], 0.1, 5.0)
    posture = q_start + np.array([0.4, 0, 0.4, 0, -0.4, 0, 0.4])
    kw = {"q_start": q_start, "posture": posture}
    free = TaskSpaceTrajectory(panda, FRAME, path, (0.0, 3.0), posture_gain=0.0, **kw)
    pulled = TaskSpaceTrajectory(panda, FRAME, path, (0.0, 3.0), posture_gain=2.0, **kw)

    def null_space_error(traj, t):
        """‖N (posture − q_d)‖ with N = I − J⁺J from Pinocchio's Jacobian and numpy's pinv."""
        q = traj.evaluate(t)[0]
        pin.computeJointJacobians(panda.model, panda.data, q)
        J = pin.getFrameJacobian(
            panda.model, panda.data, panda.model.getFrameId(FRAME), pin.LOCAL_WORLD_ALIGNED
        )[:3]
        return np.linalg.norm((np.eye(7) - np.linalg.pinv(J) @ J) @ (posture - q))

    assert null_space_error(free, 3.0) > 0.5  # without the term: the error stays ...
    assert null_space_error(pulled, 3.0) < 0.05  # ... with it: gone in the null space
    for t in (1.0, 3.0):  # and the task is the same
        assert np.linalg.norm(pulled.task_error(pulled.evaluate(t)[0], t)) < 1e-9
    assert_fd(pulled, [0.5, 2.0])


def test_pose_path(panda, q_start):
    start = hand(panda, q_start)
    R1 = start.rotation @ pin.exp3(np.array([0.0, 0.0, 0.6]))
    path = PosePath(
        [0.0, 1.5, 3.0],
        [start.translation, start.translation + np.array([0.05, 0.1, -0.05]), start.translation],
        [start.rotation, R1, start.rotation],
    )
    traj = TaskSpaceTrajectory(panda, FRAME, path, (0.0, 3.0), q_start=q_start)
    for t in np.linspace(0, 3, 31):
        q = traj.evaluate(float(t))[0]
        x, oMf = path.evaluate(float(t)), hand(panda, q)
        assert np.linalg.norm(oMf.translation - x.position) < 1e-9
        assert np.linalg.norm(pin.log3(oMf.rotation.T @ x.rotation)) < 1e-9
    assert_fd(traj, [0.3, 1.45, 1.55, 2.2])  # off the knot: the path's jerk jumps there
    before, after = traj.evaluate(1.5 - 1e-9), traj.evaluate(1.5 + 1e-9)
    for x, y in zip(before, after, strict=True):
        np.testing.assert_allclose(x, y, atol=1e-8)  # q_d, q̇_d, q̈_d continuous at the knot


def test_line_through_the_edge_of_the_workspace(panda, q_start):
    p0 = panda.frame_position(q_start, FRAME)
    path = LinePath(p0, p0 + np.array([0.9, 0, 0]), 4.0)  # Panda reaches about 0.85 m
    with pytest.raises(TrajectoryError) as info:
        TaskSpaceTrajectory(panda, FRAME, path, (0.0, 4.0), q_start=q_start)
    msg = str(info.value)
    assert "\n" not in msg
    assert "frame 'panda_hand' reaches the edge of the reachable workspace" in msg
    t_err = float(msg.split("at t = ")[1].split(" s")[0])
    assert 0.5 < t_err < 4.0


def test_circle_leaving_the_workspace_is_refused_not_extrapolated(panda):
    """Radius 2 m through the hand's start position: the IK stops where the arm is stretched
    (the solver's terminal event), and the whole trajectory is refused."""
    p0 = panda.frame_position(panda.neutral(), FRAME)
    path = CirclePath(p0 - np.array([2.0, 0, 0]), 2.0, 5.0)
    with pytest.raises(TrajectoryError, match=r"edge of the reachable workspace .* t = 0\.2"):
        TaskSpaceTrajectory(panda, FRAME, path, (0.0, 0.6))


def test_start_out_of_reach(panda, q_start):
    path = CirclePath([2.0, 0.0, 0.5], 0.1, 5.0)
    with pytest.raises(TrajectoryError, match=r"start is out of reach.*t = 0 s"):
        TaskSpaceTrajectory(panda, FRAME, path, (0.0, 1.0), q_start=q_start)


UR5_THROUGH = np.array([0.3, -1.2, 1.4, -1.0, 0.6, 0.2])


def ur5_through_the_wrist(ur5):
    """The tool's pose along the forward kinematics of a joint motion from UR5_THROUGH through
    wrist_2 = 0 (the wrist singularity) at t = 1 s, as a CallablePath."""
    m, d = ur5.model, ur5.data
    fid = m.getFrameId("tool0")
    dq = np.array([0.2, 0.1, -0.1, 0.2, -1.2, 0.1])  # wrist_2 from 0.6 to -0.6 in 2 s

    def fk_path(t):
        s, ds = t / 2.0, 1 / 2.0
        q, v = UR5_THROUGH + s * dq, ds * dq
        pin.forwardKinematics(m, d, q, v, np.zeros(6))
        pin.updateFramePlacements(m, d)
        vel = pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        oMf = d.oMf[fid]
        # ω̇ in world: the spatial acceleration's angular part (LWA) is the derivative of ω
        return oMf.translation, vel.linear, acc.linear, oMf.rotation, vel.angular, acc.angular

    return CallablePath(fk_path, orientation=True)


def test_wrist_singularity_is_named(get_model):
    """UR5, full pose, along the forward kinematics of a joint motion through wrist_2 = 0
    (the wrist singularity): reachable everywhere, singular on the way."""
    ur5 = get_model("ur5")
    qa, dq = UR5_THROUGH, np.array([0.2, 0.1, -0.1, 0.2, -1.2, 0.1])
    path = ur5_through_the_wrist(ur5)
    with pytest.raises(
        TrajectoryError, match=r"reaches a singular configuration at t = (0\.99\d|1\.00\d) s"
    ):
        TaskSpaceTrajectory(ur5, "tool0", path, (0.0, 2.0), q_start=qa)
    # short of the singularity the IK follows the joint motion (6 DOF: one solution)
    traj = TaskSpaceTrajectory(ur5, "tool0", path, (0.0, 0.5), q_start=qa)
    for t in (0.1, 0.5):
        np.testing.assert_allclose(traj.evaluate(t)[0], qa + t / 2 * dq, atol=1e-9)
        np.testing.assert_allclose(traj.evaluate(t)[1], dq / 2, atol=1e-8)
        np.testing.assert_allclose(traj.evaluate(t)[2], 0.0, atol=1e-7)


def test_joint_limit_is_named(panda, q_start):
    p0 = panda.frame_position(q_start, FRAME)
    posture = q_start.copy()
    posture[6] = 3.5  # beyond panda_joint7's upper limit 2.8973: the null space drives it there
    with pytest.raises(TrajectoryError, match=r"joint 'panda_joint7' to its upper limit at t ="):
        TaskSpaceTrajectory(
            panda, FRAME, CirclePath(p0 - [0.1, 0, 0], 0.1, 5.0), (0.0, 5.0),
            q_start=q_start, posture=posture, posture_gain=3.0,
        )  # fmt: skip


def test_bad_input(panda, q_start, circle):
    with pytest.raises(TrajectoryError, match="outside the span"):
        circle.evaluate(7.0)
    with pytest.raises(TrajectoryError, match="no frame named 'tool'"):
        TaskSpaceTrajectory(panda, "tool", circle.path, (0.0, 1.0))
    with pytest.raises(TrajectoryError, match="must be a TaskPath"):
        TaskSpaceTrajectory(panda, FRAME, lambda t: t, (0.0, 1.0))
    with pytest.raises(TrajectoryError, match="t_span"):
        TaskSpaceTrajectory(panda, FRAME, circle.path, (1.0, 0.0))


# -- near_singularity="slow" -------------------------------------------------------------------
UR5_NEAR = np.array([0.3, -1.2, 1.4, -1.0, 0.03, 0.2])  # wrist_2 = 0.03 rad: near the wrist
# singularity (wrist_1 and wrist_3 almost aligned)


@pytest.fixture(scope="module")
def wrist_pass(get_model):
    """UR5, full pose: 10 cm along y at a fixed orientation in 2 s (rest to rest) through the
    tool's pose at UR5_NEAR. The path passes the wrist singularity closely (wrist_2 down to
    0.022 rad, σ_min(J) to 0.0069) without reaching it; at its own timing wrist_1 and wrist_3
    have to spin at 8 rad/s, 2.6 times their URDF limit of 3.2 rad/s."""
    ur5 = get_model("ur5")
    fid = ur5.model.getFrameId("tool0")
    pin.framesForwardKinematics(ur5.model, ur5.data, UR5_NEAR)
    oMf = ur5.data.oMf[fid].copy()
    d = np.array([0.0, 0.05, 0.0])
    path = PosePath([0.0, 2.0], [oMf.translation - d, oMf.translation + d], [oMf.rotation] * 2)
    q_a = solve_ik(ur5, "tool0", path.evaluate(0.0), UR5_NEAR)
    slowed = TaskSpaceTrajectory(
        ur5, "tool0", path, (0.0, 2.0), q_start=q_a, near_singularity="slow"
    )
    return ur5, path, q_a, slowed


def sigma_min(model, frame, q, rows=6):
    pin.computeJointJacobians(model.model, model.data, q)
    J = pin.getFrameJacobian(
        model.model, model.data, model.model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED
    )
    return np.linalg.svd(J[:rows], compute_uv=False)[-1]


def test_refuse_names_the_singularity_the_path_passes_near(wrist_pass):
    ur5, path, q_a, _ = wrist_pass
    with pytest.raises(TrajectoryError) as info:
        TaskSpaceTrajectory(ur5, "tool0", path, (0.0, 2.0), q_start=q_a, min_singular_value=0.01)
    msg = str(info.value)
    assert "\n" not in msg and "path time" not in msg
    assert "frame 'tool0' reaches a singular configuration at t = " in msg
    assert 0.5 < float(msg.split("at t = ")[1].split(" s")[0]) < 1.3
    # at the default threshold it is accepted, but the wrist spins far beyond its limits
    fast = TaskSpaceTrajectory(ur5, "tool0", path, (0.0, 2.0), q_start=q_a)
    v = np.array([fast.evaluate(t)[1] for t in np.linspace(0.0, 2.0, 401)])
    assert (np.abs(v) / ur5.velocity_limits).max() > 2.5


def test_slowed_joint_velocities_stay_within_the_urdf_limits(wrist_pass):
    ur5, _, _, slowed = wrist_pass
    t0, t_e = slowed.t_span
    v = np.array([slowed.evaluate(t)[1] for t in np.arange(t0, t_e, 1e-3)])  # 1 ms grid
    ratio = np.abs(v).max(axis=0) / ur5.velocity_limits
    assert ratio.max() < 1.0  # the limit the slowing targets holds ...
    assert ratio.max() > 0.95  # ... and the path is slowed no more than it needs


def test_slowed_speed_dips_near_the_singular_point_and_recovers(wrist_pass):
    ur5, _, _, slowed = wrist_pass
    t0, t_e = slowed.t_span
    assert t0 == 0.0 and slowed.path_span == (0.0, 2.0)
    assert 2.2 < t_e < 2.5  # the slowed trajectory ends later than the path
    assert slowed.path_time(t_e)[0] == pytest.approx(2.0, abs=1e-9)  # at the path's end
    assert slowed.path_time(0.0) == (0.0, 1.0, 0.0)  # at rest at the start: its own speed
    times = np.arange(t0, t_e, 2e-3)
    s, sd, _ = np.array([slowed.path_time(t) for t in times]).T
    assert np.all(np.diff(s) > 0) and np.all(sd <= 1.0)
    sv = [sigma_min(ur5, "tool0", slowed.evaluate(t)[0]) for t in times]
    k, k_sv = int(np.argmin(sd)), int(np.argmin(sv))
    assert sd[k] < 0.4 and abs(times[k] - times[k_sv]) < 0.1  # slowest where it is nearest
    assert slowed.slowest is not None and slowed.slowest[0] == pytest.approx(sd[k], abs=0.01)
    assert sd[0] > 1 - 1e-9 and sd[-1] > 0.999  # and the path's own speed before and after
    with pytest.raises(TrajectoryError, match=r"outside the span .* \(the slowed path ends"):
        slowed.evaluate(t_e + 1e-3)  # never extrapolated


def test_slowed_derivatives_match_central_differences(wrist_pass):
    """q̇_d, q̈_d against q_d, q̇_d; ṡ, s̈ against s, ṡ; where the slowing starts (ṡ = 0.99), at
    the slowest point, on the way back up, and on the grid. (atol_a: the dense output's
    error 1e-12 over h = 1e-5 gives 1e-7 of noise; q̈_d reaches 10 rad/s².)"""
    _, _, _, slowed = wrist_pass
    grid = np.linspace(0.01, slowed.t_span[1] - 0.01, 40)
    sd = np.array([slowed.path_time(t)[1] for t in grid])
    k = int(np.argmax(sd < 0.99))
    starts = grid[k - 1] + (grid[k] - grid[k - 1]) * (sd[k - 1] - 0.99) / (sd[k - 1] - sd[k])
    times = [starts, slowed.slowest[1], 1.6, *grid]
    assert_fd(slowed, times, atol_v=1e-8, atol_a=1e-6)
    for t in times:
        s_p, sd_p, _ = slowed.path_time(t + H)
        s_m, sd_m, _ = slowed.path_time(t - H)
        _, sd, sdd = slowed.path_time(t)
        assert sd == pytest.approx((s_p - s_m) / (2 * H), abs=1e-8), t
        assert sdd == pytest.approx((sd_p - sd_m) / (2 * H), abs=1e-7), t


def test_slowed_ik_residual_and_no_jump(wrist_pass):
    ur5, path, _, slowed = wrist_pass
    fid = ur5.model.getFrameId("tool0")
    times = np.arange(0.0, slowed.t_span[1], 5e-3)
    Q = []
    for t in times:
        q = slowed.evaluate(float(t))[0]
        x = path.evaluate(slowed.path_time(float(t))[0])  # the path at the path time s(t)
        pin.framesForwardKinematics(ur5.model, ur5.data, q)
        oMf = ur5.data.oMf[fid]
        assert np.linalg.norm(oMf.translation - x.position) < 1e-9, t
        assert np.linalg.norm(pin.log3(oMf.rotation.T @ x.rotation)) < 1e-9, t
        assert np.linalg.norm(slowed.task_error(q, float(t))) < 1e-9, t
        Q.append(q)
    steps = np.abs(np.diff(Q, axis=0)).max(axis=0)
    assert np.all(steps <= ur5.velocity_limits * 5e-3)  # no jump between samples
    for tb in slowed._sol.ts[1:-1:5]:  # nor across the solver's steps
        before, after = slowed.evaluate(tb - 1e-10), slowed.evaluate(tb + 1e-10)
        for x, y in zip(before, after, strict=True):
            np.testing.assert_allclose(x, y, atol=1e-8)


def test_slowed_by_the_singular_value(wrist_pass):
    """PathSlowing(singular_value=σ_s) alone (no velocity limits): ṡ ≤ μ/σ_s with
    μ = 1/‖J⁺‖_F from numpy's pinv, and the derivatives (μ̇ enters s̈) still exact."""
    ur5, path, q_a, _ = wrist_pass
    slowing = PathSlowing(velocity_limits=None, singular_value=0.02)
    traj = TaskSpaceTrajectory(
        ur5, "tool0", path, (0.0, 2.0), q_start=q_a, near_singularity=slowing
    )
    fid = ur5.model.getFrameId("tool0")
    for t in np.linspace(0.0, traj.t_span[1], 60):
        q = traj.evaluate(t)[0]
        pin.computeJointJacobians(ur5.model, ur5.data, q)
        J = pin.getFrameJacobian(ur5.model, ur5.data, fid, pin.LOCAL_WORLD_ALIGNED)
        mu = 1 / np.linalg.norm(np.linalg.pinv(J))
        assert traj.path_time(t)[1] <= mu / 0.02 + 1e-12
    assert traj.slowest[0] < 0.4
    assert_fd(traj, [0.95, 1.1, traj.slowest[1], 1.6], atol_v=1e-8, atol_a=1e-6)
    _, sd_p, _ = traj.path_time(1.1 + H)
    _, sd_m, _ = traj.path_time(1.1 - H)
    assert traj.path_time(1.1)[2] == pytest.approx((sd_p - sd_m) / (2 * H), abs=1e-7)


def test_slowed_redundant_arm_with_its_posture_term(panda, q_start):
    """Panda, 10 cm circle in 0.5 s (1.6 times the elbow's limit at its own timing), the
    posture term pulling in the null space (q̇_d = p ṡ + r with r ≠ 0, whose ṙ enters s̈)."""
    p0 = panda.frame_position(q_start, FRAME)
    path = CirclePath(p0 - [0.1, 0, 0], 0.1, 0.5)
    posture = q_start + np.array([0.4, 0, 0.4, 0, -0.4, 0, 0.4])
    traj = TaskSpaceTrajectory(
        panda, FRAME, path, (0.0, 0.5), q_start=q_start, posture=posture, posture_gain=2.0,
        near_singularity="slow",
    )  # fmt: skip
    t_e = traj.t_span[1]
    v = np.array([traj.evaluate(t)[1] for t in np.linspace(0.0, t_e, 500)])
    assert 0.6 < t_e and (np.abs(v) / panda.velocity_limits).max() < 1.0
    for t in np.linspace(0.0, t_e, 50):
        q = traj.evaluate(float(t))[0]
        x = path.evaluate(traj.path_time(float(t))[0])
        assert np.linalg.norm(hand(panda, q).translation - x.position) < 1e-9
    assert_fd(traj, np.linspace(0.01, t_e - 0.01, 12), atol_v=1e-8, atol_a=1e-6)


def test_slowed_path_out_of_reach_is_refused_later(panda, q_start):
    """The line leaving Panda's workspace: slowed, it is refused where it would stall, later
    in time but at the path time where "refuse" stops it, naming the joint that needs it."""
    p0 = panda.frame_position(q_start, FRAME)
    path = LinePath(p0, p0 + np.array([0.9, 0, 0]), 4.0)
    with pytest.raises(TrajectoryError) as refused:
        TaskSpaceTrajectory(panda, FRAME, path, (0.0, 4.0), q_start=q_start)
    t_refused = float(str(refused.value).split("at t = ")[1].split(" s")[0])
    with pytest.raises(TrajectoryError) as stalled:
        TaskSpaceTrajectory(
            panda, FRAME, path, (0.0, 4.0), q_start=q_start, near_singularity="slow"
        )
    msg = str(stalled.value)
    assert "\n" not in msg
    assert "frame 'panda_hand' stalls near the edge of the reachable workspace" in msg
    assert "within its velocity limit 2.175 rad/s" in msg and "'panda_joint4'" in msg
    t = float(msg.split("at t = ")[1].split(" s")[0])
    s = float(msg.split("(path time ")[1].split(" s")[0])
    assert t > t_refused + 0.05 and abs(s - t_refused) < 0.02


def test_slow_is_refused_at_a_singularity_it_cannot_slow_for(get_model):
    """A path that goes through a singularity at joint speeds within the limits is not
    slowed, and refused where σ_min reaches the threshold, now with the path time."""
    ur5 = get_model("ur5")
    with pytest.raises(TrajectoryError, match=r"singular configuration at t = 0\.99\d s \(path"):
        TaskSpaceTrajectory(
            ur5, "tool0", ur5_through_the_wrist(ur5), (0.0, 2.0), q_start=UR5_THROUGH,
            near_singularity="slow",
        )  # fmt: skip


def test_slow_bad_input(panda, q_start, circle):
    with pytest.raises(TrajectoryError, match="near_singularity must be 'refuse', 'slow'"):
        TaskSpaceTrajectory(panda, FRAME, circle.path, (0.0, 1.0), near_singularity="fast")
    with pytest.raises(TrajectoryError, match="must be above min_singular_value"):
        TaskSpaceTrajectory(
            panda, FRAME, circle.path, (0.0, 1.0), near_singularity=PathSlowing(singular_value=1e-4)
        )
    with pytest.raises(TrajectoryError, match=r"stalls at t = 0\.000 s \(path time 0\.000 s\)"):
        TaskSpaceTrajectory(  # a circle at 0.01 s per turn: 100 times the limits from the start
            panda, FRAME, CirclePath(panda.frame_position(q_start, FRAME) - [0.1, 0, 0], 0.1, 0.01),
            (0.0, 1.0), q_start=q_start, near_singularity="slow",
        )  # fmt: skip
