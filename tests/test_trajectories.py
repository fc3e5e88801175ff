"""Reference trajectories (eq 7, eq 54): values, derivatives, validation, joint limits."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from isstrack_pin import kernels as _kernels
from isstrack_pin.exceptions import TrajectoryError, TrajectoryLimitWarning
from isstrack_pin.trajectories import (
    CallableTrajectory,
    PaperTrajectory,
    QuinticTrajectory,
    SinusoidTrajectory,
    SplineTrajectory,
    Trajectory,
    as_trajectory,
    check_joint_limits,
)

H = 1e-5  # central-difference step in s


def fd_derivatives(traj: Trajectory, t: float, h: float = H) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of q_d (→ q̇_d) and of q̇_d (→ q̈_d) at t."""
    qp, qdp, _ = traj.evaluate(t + h)
    qm, qdm, _ = traj.evaluate(t - h)
    return (qp - qm) / (2 * h), (qdp - qdm) / (2 * h)


def assert_derivatives_match_fd(traj: Trajectory, times, atol: float = 1e-7) -> None:
    for t in times:
        _, qd, qdd = traj.evaluate(float(t))
        fd_qd, fd_qdd = fd_derivatives(traj, float(t))
        np.testing.assert_allclose(qd, fd_qd, atol=atol, err_msg=f"q̇_d at t = {t}")
        np.testing.assert_allclose(qdd, fd_qdd, atol=atol, err_msg=f"q̈_d at t = {t}")


TIMES = [0.0, 0.37, 1.0, 2.5, np.pi, 7.9, 13.3]


# ---- PaperTrajectory: eq (54) --------------------------------------------------------------
@pytest.mark.parametrize("t", TIMES)
def test_paper_trajectory_is_eq54(t):
    q, qd, qdd = PaperTrajectory().evaluate(t)
    np.testing.assert_allclose(q, [np.sin(t), np.cos(2 * t)], rtol=0, atol=1e-15)
    np.testing.assert_allclose(qd, [np.cos(t), -2 * np.sin(2 * t)], rtol=0, atol=1e-15)
    np.testing.assert_allclose(qdd, [-np.sin(t), -4 * np.cos(2 * t)], rtol=0, atol=1e-15)
    for arr in (q, qd, qdd):
        assert arr.shape == (2,)


def test_paper_trajectory_derivatives_match_fd():
    traj = PaperTrajectory()
    assert traj.n == 2
    assert_derivatives_match_fd(traj, TIMES)


def test_paper_trajectory_call_and_positions():
    traj = PaperTrajectory()
    for a, b in zip(traj(0.8), traj.evaluate(0.8), strict=True):
        np.testing.assert_array_equal(a, b)
    ts = np.array([0.0, 0.5, 2.0])
    pos = traj.positions(ts)
    assert pos.shape == (3, 2)
    np.testing.assert_allclose(pos, np.column_stack([np.sin(ts), np.cos(2 * ts)]), atol=1e-15)
    # q_d(0) = [0, 1]: the paper's run starts 1 rad off the reference (q(0) = 0)
    np.testing.assert_array_equal(traj.evaluate(0.0)[0], [0.0, 1.0])


# ---- SinusoidTrajectory --------------------------------------------------------------------
def test_sinusoid_values():
    offset = np.array([0.1, -0.4, 1.2])
    amp = np.array([0.3, 0.5, 0.05])
    freq = np.array([0.25, 1.0, 2.0])
    phase = np.array([0.0, 1.0, -0.5])
    traj = SinusoidTrajectory(offset, amp, freq, phase)
    assert traj.n == 3
    for t in (0.0, 0.3, 1.7):
        w = 2 * np.pi * freq
        arg = w * t + phase
        q, qd, qdd = traj.evaluate(t)
        np.testing.assert_allclose(q, offset + amp * np.sin(arg), atol=1e-15)
        np.testing.assert_allclose(qd, amp * w * np.cos(arg), atol=1e-14)
        np.testing.assert_allclose(qdd, -amp * w**2 * np.sin(arg), atol=1e-13)


def test_sinusoid_scalar_parameters_broadcast_and_fd():
    traj = SinusoidTrajectory([0.0, 1.0], amplitude=0.2, frequency=0.5, phase=0.3)
    q, _, _ = traj.evaluate(0.0)
    np.testing.assert_allclose(q, [0.2 * np.sin(0.3), 1.0 + 0.2 * np.sin(0.3)], atol=1e-15)
    assert_derivatives_match_fd(traj, [0.0, 0.4, 1.1, 3.3])


def test_sinusoid_rejects_bad_input():
    with pytest.raises(TrajectoryError):
        SinusoidTrajectory([0.0, np.nan])
    with pytest.raises(TrajectoryError):
        SinusoidTrajectory([0.0, 0.0], amplitude=[0.1, np.inf])


# ---- QuinticTrajectory ---------------------------------------------------------------------
@pytest.fixture
def quintic():
    return QuinticTrajectory([0.2, -1.0, 0.5], [1.0, 0.5, 0.5], t0=0.5, t1=2.5)


def test_quintic_rest_at_both_ends_and_hits_goal(quintic):
    q, qd, qdd = quintic.evaluate(0.5)
    np.testing.assert_allclose(q, [0.2, -1.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(qd, 0.0, atol=1e-15)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-15)
    q, qd, qdd = quintic.evaluate(2.5)
    np.testing.assert_allclose(q, [1.0, 0.5, 0.5], atol=1e-15)
    np.testing.assert_allclose(qd, 0.0, atol=1e-14)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-13)


def test_quintic_midpoint_and_peak_velocity(quintic):
    """Minimum-jerk profile: halfway at mid-time, peak speed 15/8 · Δq / T there."""
    q, qd, qdd = quintic.evaluate(1.5)
    dq = np.array([0.8, 1.5, 0.0])
    np.testing.assert_allclose(q, np.array([0.2, -1.0, 0.5]) + 0.5 * dq, atol=1e-15)
    np.testing.assert_allclose(qd, 15.0 / 8.0 * dq / 2.0, atol=1e-14)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-13)


def test_quintic_holds_outside(quintic):
    for t, end in (
        (-3.0, [0.2, -1.0, 0.5]),
        (0.0, [0.2, -1.0, 0.5]),
        (2.6, [1.0, 0.5, 0.5]),
        (40.0, [1.0, 0.5, 0.5]),
    ):
        q, qd, qdd = quintic.evaluate(t)
        np.testing.assert_allclose(q, end, atol=1e-15)
        np.testing.assert_array_equal(qd, 0.0)
        np.testing.assert_array_equal(qdd, 0.0)


def test_quintic_derivatives_match_fd(quintic):
    assert_derivatives_match_fd(quintic, [0.6, 1.0, 1.5, 2.0, 2.4])


@pytest.mark.parametrize("t1", [1.0, 0.5, -2.0])
def test_quintic_rejects_t1_not_after_t0(t1):
    with pytest.raises(TrajectoryError):
        QuinticTrajectory([0.0], [1.0], t0=1.0, t1=t1)


def test_quintic_rejects_mismatched_or_nan_goal():
    with pytest.raises(TrajectoryError):
        QuinticTrajectory([0.0, 0.0], [1.0, 2.0, 3.0])
    with pytest.raises(TrajectoryError):
        QuinticTrajectory([0.0, 0.0], [1.0, np.nan])


# ---- SplineTrajectory ----------------------------------------------------------------------
SPLINE_T = np.array([0.0, 1.0, 2.5, 3.0, 4.5])
SPLINE_W = np.array([[0.0, 1.0], [0.8, 0.2], [-0.3, 0.9], [0.1, -0.5], [0.6, 0.0]])


@pytest.fixture
def spline():
    return SplineTrajectory(SPLINE_T, SPLINE_W)


def test_spline_passes_through_waypoints(spline):
    assert spline.n == 2
    for t, w in zip(SPLINE_T, SPLINE_W, strict=True):
        np.testing.assert_allclose(spline.evaluate(float(t))[0], w, atol=1e-14)


def test_spline_derivatives_match_fd(spline):
    # between knots (the third derivative of a cubic spline jumps at the knots)
    assert_derivatives_match_fd(spline, [0.3, 0.7, 1.6, 2.2, 2.8, 3.6, 4.2], atol=1e-6)


def test_spline_at_rest_at_both_ends_and_holds(spline):
    for t, w in ((0.0, SPLINE_W[0]), (4.5, SPLINE_W[-1]), (-1.0, SPLINE_W[0]), (9.0, SPLINE_W[-1])):
        q, qd, qdd = spline.evaluate(t)
        np.testing.assert_allclose(q, w, atol=1e-14)
        np.testing.assert_array_equal(qd, 0.0)
        np.testing.assert_array_equal(qdd, 0.0)
    # clamped: the spline's own velocity tends to zero approaching the ends
    for t in (1e-7, 4.5 - 1e-7):
        np.testing.assert_allclose(spline.evaluate(t)[1], 0.0, atol=1e-5)


@pytest.mark.parametrize("knot", [1.0, 2.5, 3.0])
def test_spline_is_c2_across_a_knot(spline, knot):
    eps = 1e-9
    before, after = spline.evaluate(knot - eps), spline.evaluate(knot + eps)
    for a, b in zip(before, after, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-6)
    # and q̈ really varies there (the check would be vacuous for a straight line)
    assert np.abs(spline.evaluate(knot)[2]).max() > 0.1


@pytest.mark.parametrize(
    "times, waypoints",
    [
        ([0.0, 1.0, 1.0], [[0.0], [1.0], [2.0]]),  # repeated time
        ([0.0, 2.0, 1.0], [[0.0], [1.0], [2.0]]),  # decreasing
        ([0.0, 1.0, 2.0], [[0.0], [np.nan], [2.0]]),  # NaN waypoint
        ([0.0, np.inf], [[0.0], [1.0]]),  # non-finite time
        ([0.0], [[0.0]]),  # one waypoint
        ([0.0, 1.0, 2.0], [[0.0], [1.0]]),  # shape mismatch
        ([0.0, 1.0], [0.0, 1.0]),  # 1-D waypoints
    ],
)
def test_spline_rejects_bad_input(times, waypoints):
    with pytest.raises(TrajectoryError):
        SplineTrajectory(times, waypoints)


# ---- CallableTrajectory and as_trajectory --------------------------------------------------
def test_callable_with_three_outputs_is_used_as_is():
    """Deliberately inconsistent derivatives: they must come back untouched (no FD)."""

    def f(t):
        return np.array([np.sin(t), t]), np.array([42.0, -7.0]), np.array([3.0, 1e3])

    traj = CallableTrajectory(f, 2)
    q, qd, qdd = traj.evaluate(0.4)
    np.testing.assert_array_equal(q, [np.sin(0.4), 0.4])
    np.testing.assert_array_equal(qd, [42.0, -7.0])
    np.testing.assert_array_equal(qdd, [3.0, 1e3])


def test_callable_q_only_gets_fd_derivatives():
    traj = CallableTrajectory(lambda t: np.array([np.sin(3 * t), t**3, np.exp(-t)]), 3)
    for t in (0.0, 0.6, 1.9):
        q, qd, qdd = traj.evaluate(t)
        np.testing.assert_allclose(q, [np.sin(3 * t), t**3, np.exp(-t)], atol=1e-15)
        np.testing.assert_allclose(qd, [3 * np.cos(3 * t), 3 * t**2, -np.exp(-t)], atol=1e-6)
        np.testing.assert_allclose(qdd, [-9 * np.sin(3 * t), 6 * t, np.exp(-t)], atol=1e-5)


def test_callable_scalar_for_one_joint():
    traj = CallableTrajectory(lambda t: np.cos(t), 1)
    q, qd, qdd = traj.evaluate(1.0)
    assert q.shape == qd.shape == qdd.shape == (1,)
    np.testing.assert_allclose(
        [q[0], qd[0], qdd[0]], [np.cos(1.0), -np.sin(1.0), -np.cos(1.0)], atol=1e-5
    )


def test_as_trajectory_wraps_callables_and_keeps_trajectories():
    traj = PaperTrajectory()
    assert as_trajectory(traj, 2) is traj
    wrapped = as_trajectory(lambda t: np.array([t, 2 * t]), 2)
    assert isinstance(wrapped, CallableTrajectory)
    np.testing.assert_allclose(wrapped.evaluate(1.0)[1], [1.0, 2.0], atol=1e-8)


def test_as_trajectory_dimension_mismatch():
    with pytest.raises(TrajectoryError, match="dimension 2"):
        as_trajectory(PaperTrajectory(), 3)
    with pytest.raises(TrajectoryError):
        as_trajectory(lambda t: np.zeros(4), 2)  # the callable returns the wrong length
    with pytest.raises(TrajectoryError):
        as_trajectory(lambda t: (np.zeros(2), np.zeros(3), np.zeros(2)), 2)


@pytest.mark.parametrize("obj", [3.0, "sin", [0.0, 1.0], None])
def test_as_trajectory_rejects_non_callables(obj):
    with pytest.raises(TrajectoryError, match="callable"):
        as_trajectory(obj, 2)


def test_as_trajectory_rejects_nan_output():
    with pytest.raises(TrajectoryError):
        as_trajectory(lambda t: np.array([np.nan, 0.0]), 2)


def test_callable_rejects_bad_step():
    with pytest.raises(TrajectoryError):
        CallableTrajectory(lambda t: np.zeros(2), 2, h=0.0)


# ---- check_joint_limits --------------------------------------------------------------------
def first_exit(offset: float, amp: float, omega: float, bound: float) -> float:
    """First t > 0 with offset + amp·sin(ωt) > bound."""
    return float(np.arcsin((bound - offset) / amp) / omega)


def test_check_joint_limits_names_joint_and_time(get_model):
    panda = get_model("panda")
    hi = panda.position_limits[1]
    center = panda.neutral()
    amp = np.zeros(7)
    amp[1] = 2.0  # panda_joint2: ±1.7628 around 0
    amp[5] = 2.5  # panda_joint6: [-0.0175, 3.7525] around 1.8675
    traj = SinusoidTrajectory(center, amplitude=amp, frequency=0.25)
    omega = 2 * np.pi * 0.25
    t1, samples = 4.0, 500
    with pytest.warns(TrajectoryLimitWarning) as record:
        found = check_joint_limits(traj, panda, 0.0, t1, samples=samples)
    names = [name for name, _ in found]
    assert sorted(names) == ["panda_joint2", "panda_joint6"]
    step = t1 / (samples - 1)
    expected = {
        "panda_joint2": first_exit(center[1], amp[1], omega, hi[1]),
        "panda_joint6": first_exit(center[5], amp[5], omega, hi[5]),
    }
    times = dict(found)
    for name, t_exact in expected.items():
        # the first sampled time past the exact crossing
        assert t_exact <= times[name] <= t_exact + step
    messages = [str(w.message) for w in record]
    assert len(messages) == 2
    for name in expected:
        (msg,) = [m for m in messages if name in m]
        match = re.search(r"t = ([0-9.]+) s", msg)
        assert match is not None, msg
        assert float(match.group(1)) == pytest.approx(times[name], abs=5e-4)


def test_check_joint_limits_small_motion_is_silent(get_model):
    panda = get_model("panda")
    traj = SinusoidTrajectory(panda.neutral(), amplitude=0.05, frequency=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_joint_limits(traj, panda, 0.0, 5.0) == []


@pytest.mark.parametrize(
    "traj",
    [
        SinusoidTrajectory([0.1, -0.4, 0.7], [0.2, 0.5, 0.1], [0.3, 1.1, 0.05], [0.0, 1.0, -2.0]),
        SinusoidTrajectory([0.0], 0.3),
        PaperTrajectory(),
        QuinticTrajectory([0.0, 1.0], [1.0, -1.0], 0.0, 2.0),
    ],
    ids=["sinusoid", "sinusoid-1dof", "paper", "quintic (the generic form)"],
)
@pytest.mark.parametrize("compiled", [True, False], ids=["kernel", "numpy"])
def test_evaluate_stacked_is_evaluate_at_each_time(traj, compiled, monkeypatch):
    """evaluate_stacked (the sinusoid's is a kernel, or shares its numpy products), which the
    compiled law and the sampled step take, equals evaluate at each time."""
    if not compiled:
        monkeypatch.setattr(_kernels, "AVAILABLE", False)
    for times in [(0.0, 0.0005), (1.3, 1.8), (-0.2, 7.0), (0.7,), (0.1, 0.2, 3.0)]:
        got = traj.evaluate_stacked(*times)
        want = np.array([x for t in times for x in traj.evaluate(t)])
        assert got.shape == (3 * len(times), traj.n) and got.dtype == np.float64
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14)
