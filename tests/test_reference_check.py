"""check_reference: each limit found where it is broken (against closed forms), nothing found
on a reference that keeps them, and the sample period against the fastest content."""

from __future__ import annotations

import numpy as np
import pytest

from isstrack_pin.control.feedforward import nominal_input
from isstrack_pin.exceptions import TrajectoryError
from isstrack_pin.studies.reference_check import check_reference, fastest_content
from isstrack_pin.trajectories import SinusoidTrajectory


@pytest.fixture(scope="module")
def panda(get_model):
    return get_model("panda")


def test_a_gentle_sine_passes(panda):
    ref = SinusoidTrajectory(panda.neutral(), amplitude=0.1, frequency=0.25)
    check = check_reference(panda, ref, (0.0, 16.0), sample_period=1e-3)
    assert check.ok, check.lines()
    # closed forms: |q̇_d| ≤ a·2πf, reached; f_c = f
    np.testing.assert_allclose(check.max_velocity, 0.1 * 2 * np.pi * 0.25, rtol=1e-3)
    assert check.fastest_frequency == pytest.approx(0.25, abs=2 / 16.0)
    u = nominal_input(panda, ref, np.linspace(0, 16, 2048))
    np.testing.assert_allclose(check.max_torque, np.abs(u).max(axis=0))


def test_velocity_limit_found_first_where_it_is_broken(panda):
    # joint 1: q̇ = a ω cos(ωt); a ω = 3 rad/s > 2.175 → first above at cos(ωt) = 2.175/3
    a, f = 3.0 / (2 * np.pi * 0.5), 0.5
    ref = SinusoidTrajectory(panda.neutral(), amplitude=[a, 0, 0, 0, 0, 0, 0], frequency=f)
    check = check_reference(panda, ref, (0.0, 2.0), torque_limits=None, samples=20001)
    kinds = {(p.kind, p.joint) for p in check.problems}
    assert ("velocity", "panda_joint1") in kinds
    vel = next(p for p in check.problems if p.kind == "velocity")
    # q̇ starts at its maximum 3 > 2.175 at t = 0
    assert vel.t == 0.0 and vel.value == pytest.approx(3.0, rel=1e-12)
    assert vel.limit == pytest.approx(2.175)
    line = (
        "velocity of joint 'panda_joint1' reaches 3 rad/s at t = 0.000 s, beyond its limit ±2.175"
    )
    assert line in vel.line()
    # position: q1 = a sin(ωt) crosses 2.8973 ... a = 0.955: never; no position problem
    assert ("position", "panda_joint1") not in kinds


def test_position_and_torque_limits(panda):
    c = panda.neutral()
    ref = SinusoidTrajectory(c, amplitude=[0, 0, 0, 1.6, 0, 0, 0], frequency=0.1, phase=0.0)
    check = check_reference(panda, ref, (0.0, 5.0), samples=5001)
    pos = [p for p in check.problems if p.kind == "position"]
    assert [p.joint for p in pos] == ["panda_joint4"]
    # q4 = −π/2 + 1.6 sin(2π 0.1 t) passes −0.0698 at sin = (π/2 − 0.0698)/1.6
    t_cross = np.arcsin((np.pi / 2 - 0.0698) / 1.6) / (2 * np.pi * 0.1)
    assert pos[0].t == pytest.approx(t_cross, abs=1e-3)
    # torque: numbers below the gravity load are broken at once
    check = check_reference(panda, SinusoidTrajectory(c, 0.0), (0.0, 1.0), torque_limits=1.0)
    torque = {p.joint for p in check.problems if p.kind == "torque"}
    u = nominal_input(panda, SinusoidTrajectory(c, 0.0), [0.0])[0]
    assert torque == {panda.joint_names[i] for i in np.flatnonzero(np.abs(u) > 1.0)}
    assert torque


def test_sample_period_against_the_fastest_content(panda):
    ref = SinusoidTrajectory(panda.neutral(), amplitude=0.01, frequency=5.0)
    check = check_reference(panda, ref, (0.0, 4.0), sample_period=0.02)  # 10 samples/period
    [prob] = [p for p in check.problems if p.kind == "sample period"]
    assert check.fastest_frequency == pytest.approx(5.0, abs=0.25)
    assert prob.limit == pytest.approx(1 / (20 * check.fastest_frequency))
    assert "sample period 0.02 s is too long" in prob.line()
    assert check_reference(panda, ref, (0.0, 4.0), sample_period=0.005).ok


def test_fastest_content_of_two_tones():
    t = np.arange(4096) * 1e-3
    x = np.column_stack([np.sin(2 * np.pi * 3 * t), 0.05 * np.sin(2 * np.pi * 40 * t)])
    assert fastest_content(x, 1e-3) == pytest.approx(3.0, abs=0.5)  # 40 Hz: < 1 % energy
    x[:, 1] *= 20
    assert fastest_content(x, 1e-3) == pytest.approx(40.0, abs=0.5)
    assert fastest_content(np.ones((100, 2)), 1e-3) == 0.0
    # a tone slower than the window resolves (here 0.2 Hz in 4 s) is no fast content
    assert fastest_content(np.sin(2 * np.pi * 0.2 * t)[:, None], 1e-3) == 0.0
    # a ramp of q̈_d (a cubic q_d) neither
    assert fastest_content(t[:, None] * 3.0, 1e-3) == 0.0


def test_bad_input(panda):
    ref = SinusoidTrajectory(np.zeros(2), 0.1)
    with pytest.raises(TrajectoryError, match="2 joints, the robot 7"):
        check_reference(panda, ref, (0.0, 1.0))
    with pytest.raises(TrajectoryError, match="t_span"):
        check_reference(panda, SinusoidTrajectory(panda.neutral(), 0.1), (1.0, 1.0))


def test_first_times_of_velocity_and_torque(panda):
    # q̇_1 = 3 sin(ωt): first above 2.175 rad/s at sin(ωt) = 2.175/3 (and again after 1 s)
    w = 2 * np.pi * 0.5
    amp = np.zeros(7)
    amp[0] = 3.0 / w
    ref = SinusoidTrajectory(panda.neutral(), amplitude=amp, frequency=0.5, phase=-np.pi / 2)
    check = check_reference(panda, ref, (0.0, 1.5), torque_limits=None, samples=30001)
    [vel] = [p for p in check.problems if p.kind == "velocity"]
    assert vel.t == pytest.approx(np.arcsin(2.175 / 3.0) / w, abs=1e-4)
    # torque of joint 1 (vertical axis: no gravity) with q̈_1 = 0 at t = 0: half its
    # largest |u_d| is first reached where u_d says, not at the start
    ref = SinusoidTrajectory(panda.neutral(), amplitude=amp, frequency=0.5)
    times = np.linspace(0.0, 1.5, 1501)
    u1 = np.abs(nominal_input(panda, ref, times)[:, 0])
    limits = np.full(7, 1e9)
    limits[0] = 0.5 * u1.max()
    check = check_reference(panda, ref, (0.0, 1.5), torque_limits=limits, samples=1501)
    [torque] = [p for p in check.problems if p.kind == "torque"]
    expected = times[np.argmax(u1 > limits[0])]
    assert torque.joint == "panda_joint1" and torque.t == expected > 0.05
