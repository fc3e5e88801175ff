"""WaypointTrajectory: Ruckig-timed waypoints. Limits at fine resolution, the waypoints
reached, derivatives against central differences, continuity across the joins, the online
retarget, bad input."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from isstrack_pin.exceptions import MissingExtraError, TrajectoryError
from isstrack_pin.trajectories.waypoints import (
    WaypointTrajectory,
    model_velocity_limits,
    parse_limits,
)

pytest.importorskip("ruckig")

A_MAX = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]) / 2  # rad/s², half Franka's
J_MAX = 100.0  # rad/s³


@pytest.fixture(scope="module")
def panda(get_model):
    return get_model("panda")


@pytest.fixture(scope="module")
def waypoints(panda):
    q0 = panda.neutral()
    return np.array(
        [
            q0,
            q0 + 0.4,
            q0 + np.linspace(-0.5, 0.5, 7),
            q0 + np.array([2.5, 0, -2.5, 0, 2.5, 0, -2.5]),  # long moves: the velocity limit binds
            q0 - 0.3 * (-1.0) ** np.arange(7),
        ]
    )


@pytest.fixture(scope="module")
def traj(panda, waypoints):
    return WaypointTrajectory.from_model(panda, waypoints, A_MAX, J_MAX, t0=0.5)


def states(traj, times):
    out = [traj.evaluate(float(t)) for t in times]
    return tuple(np.array([s[i] for s in out]) for i in range(3))


def test_limits_hold_at_fine_resolution(panda, traj):
    v_max = panda.velocity_limits
    np.testing.assert_allclose(traj.max_velocity, v_max)  # the URDF's: 2.175 / 2.61 rad/s
    dt = 5e-4
    times = np.arange(traj.t0 - 0.1, traj.t_final + 0.1, dt)
    _, qd, qdd = states(traj, times)
    assert np.all(np.abs(qd) <= v_max * (1 + 1e-9))
    assert np.all(np.abs(qdd) <= A_MAX * (1 + 1e-9))
    jerk = np.diff(qdd, axis=0) / dt  # q̈_d is continuous: a difference bounds the jerk
    assert np.all(np.abs(jerk) <= J_MAX * (1 + 1e-6))
    # the limits are used, not just respected: some joint reaches each of them
    assert np.max(np.abs(qd) / v_max) > 0.999
    assert np.max(np.abs(qdd) / A_MAX) > 0.999
    assert np.max(np.abs(jerk)) > 0.99 * J_MAX


def test_passes_through_each_waypoint_at_rest(traj, waypoints):
    assert traj.arrival_times[0] == traj.t0
    assert np.all(np.diff(traj.arrival_times) > 0)
    for t, w in zip(traj.arrival_times, waypoints, strict=True):
        q, qd, qdd = traj.evaluate(float(t))
        np.testing.assert_allclose(q, w, rtol=0, atol=1e-12)
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
        np.testing.assert_allclose(qdd, 0.0, atol=1e-10)
    # held before the start and after the end
    np.testing.assert_array_equal(traj.evaluate(traj.t0 - 1.0)[0], waypoints[0])
    np.testing.assert_allclose(traj.evaluate(traj.t_final + 5.0)[0], waypoints[-1], atol=1e-12)


def test_derivatives_match_central_differences(traj):
    h = 1e-5
    rng = np.random.default_rng(21)
    for t in rng.uniform(traj.t0, traj.t_final, 40):
        q_p, qd_p, _ = traj.evaluate(t + h)
        q_m, qd_m, _ = traj.evaluate(t - h)
        _, qd, qdd = traj.evaluate(t)
        np.testing.assert_allclose(qd, (q_p - q_m) / (2 * h), atol=1e-8, err_msg=f"t = {t}")
        np.testing.assert_allclose(qdd, (qd_p - qd_m) / (2 * h), atol=1e-6, err_msg=f"t = {t}")


@pytest.mark.parametrize("k", [1, 2, 3])
def test_continuous_across_the_joins(traj, k):
    tb, eps = float(traj.arrival_times[k]), 1e-9
    before, after = traj.evaluate(tb - eps), traj.evaluate(tb + eps)
    for i, bound in enumerate((1e-8, 1e-8, 2 * J_MAX * eps * 1.01 + 1e-12)):
        assert np.max(np.abs(after[i] - before[i])) <= bound, ("q", "q̇", "q̈")[i]


def test_retarget_online_is_continuous_and_reaches_the_new_goal(panda, waypoints):
    traj = WaypointTrajectory.from_model(panda, waypoints[:2], A_MAX, J_MAX)
    old = WaypointTrajectory.from_model(panda, waypoints[:2], A_MAX, J_MAX)
    t_c = 0.37 * traj.t_final  # mid-motion: moving and accelerating
    assert np.linalg.norm(traj.evaluate(t_c)[1]) > 0.1
    goal = waypoints[2]
    arrivals = traj.retarget(t_c, [goal])
    for t in (0.1, t_c - 1e-9):  # before the change nothing changed
        for a, b in zip(traj.evaluate(t), old.evaluate(t), strict=True):
            np.testing.assert_array_equal(a, b)
    eps = 1e-9
    before, after = traj.evaluate(t_c - eps), traj.evaluate(t_c + eps)
    for i, bound in enumerate((1e-8, 1e-8, 2 * J_MAX * eps * 1.01 + 1e-12)):
        assert np.max(np.abs(after[i] - before[i])) <= bound, ("q", "q̇", "q̈")[i]
    np.testing.assert_allclose(traj.evaluate(float(arrivals[0]))[0], goal, atol=1e-12)
    np.testing.assert_allclose(traj.evaluate(float(arrivals[0]) + 1)[0], goal, atol=1e-12)
    _, qd, qdd = states(traj, np.arange(t_c, arrivals[0], 1e-3))
    assert np.all(np.abs(qd) <= traj.max_velocity * (1 + 1e-9))
    assert np.all(np.abs(qdd) <= A_MAX * (1 + 1e-9))


def test_single_waypoint_is_held(panda):
    q0 = panda.neutral()
    traj = WaypointTrajectory([q0, q0], 1.0, 1.0, 1.0)
    for t in (-1.0, 0.0, 3.0):
        q, qd, qdd = traj.evaluate(t)
        np.testing.assert_array_equal(q, q0)
        assert not qd.any() and not qdd.any()


def test_bad_input(panda, waypoints):
    with pytest.raises(TrajectoryError, match="max_jerk must be positive"):
        WaypointTrajectory(waypoints, 1.0, 1.0, 0.0)
    with pytest.raises(TrajectoryError, match="max_velocity needs 1 or 7 values"):
        WaypointTrajectory(waypoints, [1.0, 2.0], 1.0, 1.0)
    with pytest.raises(TrajectoryError, match="finite"):
        WaypointTrajectory(np.full((2, 7), np.nan), 1.0, 1.0, 1.0)
    outside = waypoints.copy()
    outside[1, 3] = 5.0
    with pytest.raises(TrajectoryError, match=r"waypoint 1 is outside .* panda_joint4"):
        WaypointTrajectory.from_model(panda, outside, 1.0, 1.0)


def test_velocity_limits_missing_in_the_urdf(get_model):
    arm = get_model("urdf_arm")  # reparametrised: no URDF velocity limits in θ
    with pytest.raises(TrajectoryError, match="no URDF velocity limits; give max_velocity"):
        model_velocity_limits(arm)


def test_parse_limits(panda):
    v, a, j = parse_limits("urdf", panda)
    np.testing.assert_array_equal(v, panda.velocity_limits)
    assert a.tolist() == [5.0] * 7 and j.tolist() == [50.0] * 7
    v, a, j = parse_limits("1,2,3", panda)
    assert (v[0], a[0], j[0]) == (1.0, 2.0, 3.0)
    assert parse_limits("urdf,4,30", panda)[2][0] == 30.0
    for bad in ("fast", "1,2", "urdf,1", "1,-2,3"):
        with pytest.raises(TrajectoryError):
            parse_limits(bad, panda)


def test_missing_ruckig_names_the_extra(monkeypatch, waypoints):
    monkeypatch.setitem(sys.modules, "ruckig", None)
    with pytest.raises(MissingExtraError, match=r"isstrack_pin\[references\]"):
        WaypointTrajectory(waypoints, 1.0, 1.0, 1.0)


def test_online_retarget_in_a_sampled_loop(panda, waypoints):
    """The documented online use: retarget at a sample, before step(t, q); the loop keeps
    tracking through the change and ends at the new goal."""
    from isstrack_pin import ISSTrackingController, ModelPlant

    ref = WaypointTrajectory.from_model(panda, waypoints[:2], A_MAX, J_MAX)
    ctrl = ISSTrackingController(panda, ref, kappa=5.0)
    plant = ModelPlant(panda)
    q0 = ref.evaluate(0.0)[0]
    plant.reset(q0, np.zeros(7))
    ctrl.reset(0.0, q0)
    h, goal, worst = 1e-3, waypoints[0] - 0.1 * (-1.0) ** np.arange(7), 0.0
    t_change, arrival = 0.3, None
    for k in range(int(1.6 / h)):
        t = k * h
        if k == int(t_change / h):
            arrival = ref.retarget(t, [goal])[0]
        u = ctrl.step(t, plant.q)
        worst = max(worst, float(np.linalg.norm(plant.q - ref.evaluate(t)[0])))
        plant.step(u, h)
    assert arrival is not None and arrival < 1.5
    assert np.linalg.norm(ref.evaluate(t_change)[1]) > 0.1  # changed while moving
    np.testing.assert_allclose(ref.evaluate(1.6)[0], goal, atol=1e-12)
    assert worst < 0.02  # rad: tracked through the change
    assert np.linalg.norm(plant.q - goal) < 5e-3
