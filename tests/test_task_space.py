"""TaskSpaceTrajectory: the IK residual along the path, derivatives against central
differences, continuity across the solver's steps, the null-space posture term, and one clear
line for a singularity, an unreachable path or a joint limit."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from isstrack_pin.exceptions import TrajectoryError
from isstrack_pin.trajectories.paths import CallablePath, CirclePath, LinePath, PosePath
from isstrack_pin.trajectories.task_space import TaskSpaceTrajectory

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


def test_wrist_singularity_is_named(get_model):
    """UR5, full pose, along the forward kinematics of a joint motion through wrist_2 = 0
    (the wrist singularity): reachable everywhere, singular on the way."""
    ur5 = get_model("ur5")
    m, d = ur5.model, ur5.data
    fid = m.getFrameId("tool0")
    qa = np.array([0.3, -1.2, 1.4, -1.0, 0.6, 0.2])
    dq = np.array([0.2, 0.1, -0.1, 0.2, -1.2, 0.1])  # wrist_2 from 0.6 to -0.6 in 2 s

    def fk_path(t):
        s, ds = t / 2.0, 1 / 2.0
        q, v = qa + s * dq, ds * dq
        pin.forwardKinematics(m, d, q, v, np.zeros(6))
        pin.updateFramePlacements(m, d)
        vel = pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        oMf = d.oMf[fid]
        # ω̇ in world: the spatial acceleration's angular part (LWA) is the derivative of ω
        return oMf.translation, vel.linear, acc.linear, oMf.rotation, vel.angular, acc.angular

    path = CallablePath(fk_path, orientation=True)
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
