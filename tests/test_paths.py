"""Task-space paths: the geometry they promise (circle radius and plane, poses reached at
rest) and their derivatives against central differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from isstrack_pin.exceptions import TrajectoryError
from isstrack_pin.trajectories.paths import (
    CallablePath,
    CirclePath,
    LinePath,
    PosePath,
    read_path_csv,
)

H = 1e-5


def assert_fd(path, times, atol=1e-7):
    """ṗ, p̈ (and ω, ω̇ for a pose) against central differences of p, ṗ (R, ω)."""
    for t in times:
        x, xp, xm = path.evaluate(t), path.evaluate(t + H), path.evaluate(t - H)
        np.testing.assert_allclose(x.velocity, (xp.position - xm.position) / (2 * H), atol=atol)
        np.testing.assert_allclose(x.acceleration, (xp.velocity - xm.velocity) / (2 * H), atol=atol)
        if x.rotation is not None:
            # ω̂ = Ṙ Rᵀ (world angular velocity), from the rotations either side
            omega = pin.log3(xp.rotation @ xm.rotation.T) / (2 * H)
            np.testing.assert_allclose(x.angular_velocity, omega, atol=atol)
            np.testing.assert_allclose(
                x.angular_acceleration,
                (xp.angular_velocity - xm.angular_velocity) / (2 * H),
                atol=atol,
            )


def test_circle_geometry_and_derivatives():
    c = np.array([0.4, -0.1, 0.5])
    path = CirclePath(c, 0.1, 5.0, normal=(0, 1, 1), start_direction=(1, 0, 0))
    n = np.array([0, 1, 1]) / np.sqrt(2)
    ts = np.linspace(0, 5, 37)
    P = path.positions(ts)
    np.testing.assert_allclose(np.linalg.norm(P - c, axis=1), 0.1, atol=1e-15)
    np.testing.assert_allclose((P - c) @ n, 0.0, atol=1e-15)  # in the plane
    np.testing.assert_allclose(P[0], c + np.array([0.1, 0, 0]), atol=1e-15)
    np.testing.assert_allclose(P[-1], P[0], atol=1e-15)  # one turn in one period
    speed = np.linalg.norm(path.evaluate(1.3).velocity)
    assert speed == pytest.approx(2 * np.pi * 0.1 / 5.0, rel=1e-14)
    # counter-clockwise about the normal
    x = path.evaluate(0.7)
    assert np.cross(x.position - c, x.velocity) @ n > 0
    assert_fd(path, [0.0, 0.37, 2.5, 4.99])


def test_pose_path_reaches_each_pose_at_rest_and_is_c2():
    rng = np.random.default_rng(3)
    R = [pin.exp3(rng.normal(size=3)) for _ in range(3)]
    P = rng.normal(size=(3, 3))
    path = PosePath([0.0, 1.0, 2.5], P, np.array(R))
    assert path.has_orientation
    for t, p, Rk in zip([0.0, 1.0, 2.5], P, R, strict=True):
        x = path.evaluate(t)
        np.testing.assert_allclose(x.position, p, atol=1e-15)
        np.testing.assert_allclose(x.rotation, Rk, atol=1e-12)
        for d in (x.velocity, x.acceleration, x.angular_velocity, x.angular_acceleration):
            np.testing.assert_allclose(d, 0.0, atol=1e-12)
    assert_fd(path, [0.1, 0.5, 0.93, 1.2, 2.0, 2.45])
    # held outside the times
    np.testing.assert_allclose(path.evaluate(-3.0).position, P[0])
    np.testing.assert_allclose(path.evaluate(9.0).rotation, R[-1], atol=1e-12)


def test_pose_path_rotates_about_one_axis_per_segment():
    R0, R1 = np.eye(3), pin.exp3(np.array([0.0, 0.0, 1.2]))
    path = PosePath([0.0, 2.0], np.zeros((2, 3)), [R0, R1])
    x = path.evaluate(1.0)  # half way in s: half the angle
    np.testing.assert_allclose(x.rotation, pin.exp3(np.array([0, 0, 0.6])), atol=1e-14)
    np.testing.assert_allclose(np.cross(x.angular_velocity, [0, 0, 1]), 0.0, atol=1e-15)


def test_line_path():
    path = LinePath([0, 0, 0], [0.3, 0, 0.4], 2.0, t0=1.0)
    np.testing.assert_allclose(path.evaluate(1.0).position, 0.0)
    np.testing.assert_allclose(path.evaluate(3.0).position, [0.3, 0, 0.4], atol=1e-15)
    np.testing.assert_allclose(path.evaluate(2.0).position, [0.15, 0, 0.2], atol=1e-15)
    assert not path.has_orientation and path.evaluate(2.0).rotation is None
    assert_fd(path, [1.2, 2.0, 2.9])


def test_callable_path_checks_what_it_returns():
    good = CallablePath(lambda t: (np.full(3, t), np.ones(3), np.zeros(3)))
    np.testing.assert_allclose(good.evaluate(2.0).position, 2.0)
    with pytest.raises(TrajectoryError, match="must return 6 arrays"):
        CallablePath(lambda t: (np.zeros(3),) * 3, orientation=True).evaluate(0.0)
    with pytest.raises(TrajectoryError, match="non-finite"):
        CallablePath(lambda t: (np.full(3, np.nan),) * 3).evaluate(0.0)
    with pytest.raises(TrajectoryError, match="failed at t = 0"):
        CallablePath(lambda t: 1 / 0).evaluate(0.0)


def test_bad_paths():
    with pytest.raises(TrajectoryError, match="radius must be positive"):
        CirclePath([0, 0, 0], -1.0, 1.0)
    with pytest.raises(TrajectoryError, match="center must be 3 finite"):
        CirclePath([0, 0], 1.0, 1.0)
    with pytest.raises(TrajectoryError, match="strictly increasing"):
        PosePath([0, 0], np.zeros((2, 3)))
    with pytest.raises(TrajectoryError, match="not a rotation"):
        PosePath([0, 1], np.zeros((2, 3)), [np.eye(3), 2 * np.eye(3)])


def test_read_path_csv(tmp_path):
    f = tmp_path / "poses.csv"
    f.write_text(
        "t,x,y,z,qx,qy,qz,qw\n0,0.5,0,0.4,0,0,0,1\n2,0.5,0.2,0.4,0,0,0.3826834,0.9238795\n"
    )
    path = read_path_csv(f)
    assert path.has_orientation
    np.testing.assert_allclose(
        path.evaluate(2.0).rotation, pin.exp3(np.array([0, 0, np.pi / 4])), atol=1e-7
    )
    g = tmp_path / "points.csv"
    g.write_text("t,x,y,z\n0,0,0,0\n1,1,0,0\n")
    assert not read_path_csv(g).has_orientation
    bad = tmp_path / "bad.csv"
    bad.write_text("time,x,y\n0,1,2\n")
    with pytest.raises(TrajectoryError, match="header must be t,x,y,z"):
        read_path_csv(bad)
    with pytest.raises(TrajectoryError, match="cannot read"):
        read_path_csv(tmp_path / "missing.csv")
