"""The speed law of a slowed task-space path (trajectories/slowing.py) against its
definitions: g against the plain P-norm formula, the velocity bound it promises, ġ against
central differences along smooth synthetic pieces, and the choices and their errors."""

from __future__ import annotations

import numpy as np
import pytest

from isstrack_pin import PathSlowing
from isstrack_pin.exceptions import TrajectoryError
from isstrack_pin.trajectories.slowing import P, SpeedLaw, path_slowing

V = np.array([2.0, 1.0, np.inf, 3.0])  # joint 2 not limited


def plain_speed(p, r, v, mu=np.inf, sigma_slow=None):
    """(1 + Σ cᴾ)^(−1/P) written out, without the overflow scaling of the library."""
    li = np.isfinite(v)
    c = list(p[li] / (v[li] - np.sqrt(r[li] ** 2 + (1e-6 * v[li]) ** 2)))
    if sigma_slow is not None:
        c.append(sigma_slow / mu)
    return (1 + np.sum(np.array(c) ** P)) ** (-1 / P)


def pieces(t):
    """Smooth synthetic p(t), r(t), μ(t) and their exact derivatives (shape (4,))."""
    w = np.array([1.0, 1.7, 2.3, 0.6])
    p = np.array([3.0, -1.5, 50.0, 2.0]) * np.sin(w * t + 0.3)
    p_dot = np.array([3.0, -1.5, 50.0, 2.0]) * w * np.cos(w * t + 0.3)
    r = np.array([0.2, -0.1, 4.0, 0.3]) * np.cos(w * t)
    r_dot = -np.array([0.2, -0.1, 4.0, 0.3]) * w * np.sin(w * t)
    mu = 0.03 + 0.02 * np.sin(1.3 * t)
    return p, r, mu, p_dot, r_dot, 0.026 * np.cos(1.3 * t)


def test_speed_is_the_p_norm_and_keeps_the_velocities_within_the_limits():
    law = SpeedLaw(V, None, 0.05)
    rng = np.random.default_rng(3)
    for _ in range(200):
        p = rng.normal(scale=5.0, size=4)
        r = rng.normal(scale=0.3, size=4)
        g = law.speed(p, r)
        assert g == pytest.approx(plain_speed(p, r, V), rel=1e-12)
        li = np.isfinite(V)
        assert np.all(np.abs(p[li] * g + r[li]) < V[li])  # the promise of the module
        assert 0 < g <= 1


def test_speed_limits():
    law = SpeedLaw(V, None, 0.05)
    assert law.speed(np.zeros(4), np.zeros(4)) == 1.0  # at rest: the path's own speed
    small = np.array([0.2, 0.1, 100.0, 0.3])  # every c ≤ 0.1 (joint 2 is not limited)
    assert law.speed(small, np.zeros(4)) > 1 - 1e-8
    huge = np.array([0.0, 1e200, 0.0, 0.0])  # no overflow
    assert 0 < law.speed(huge, np.zeros(4)) < 1e-199
    assert law.speed(np.ones(4), np.array([0.0, 1.0, 0.0, 0.0])) == 0.0  # r alone at the limit
    assert law.binding(np.array([0.1, 0.5, 9.0, 0.2]), np.zeros(4)) == 1
    assert law.binding(np.ones(4), np.array([0.0, 1.5, 0.0, 0.0])) == 1
    with_sigma = SpeedLaw(V, 0.05, 0.05)
    assert with_sigma.binding(np.zeros(4), np.zeros(4), mu=0.01) == -1
    g = with_sigma.speed(np.zeros(4), np.zeros(4), mu=0.01)
    assert g == pytest.approx(plain_speed(np.zeros(4), np.zeros(4), V, 0.01, 0.05), rel=1e-12)
    assert g < 0.01 / 0.05  # slowed in proportion to μ / σ_slow at least


@pytest.mark.parametrize("sigma_slow", [None, 0.04])
def test_rate_matches_central_differences(sigma_slow):
    law = SpeedLaw(V, sigma_slow, 0.05)
    h = 1e-6
    for t in np.linspace(0.0, 6.0, 37):
        p, r, mu, p_dot, r_dot, mu_dot = pieces(t)
        g = law.speed(p, r, mu)
        fd = (law.speed(*pieces(t + h)[:3]) - law.speed(*pieces(t - h)[:3])) / (2 * h)
        assert law.rate(g, p, r, p_dot, r_dot, mu, mu_dot) == pytest.approx(fd, abs=1e-8), t


def test_choices_and_bad_input(get_model):
    assert path_slowing("refuse") is None
    assert path_slowing("slow") == PathSlowing()
    mine = PathSlowing(velocity_limits=1.0, min_speed=0.1)
    assert path_slowing(mine) is mine
    with pytest.raises(TrajectoryError, match="'refuse', 'slow' or a PathSlowing"):
        path_slowing("fast")
    for kwargs, match in (
        ({"min_speed": 0.0}, "min_speed must be in"),
        ({"min_speed": 1.0}, "min_speed must be in"),
        ({"singular_value": -1.0}, "singular_value must be positive"),
        ({"velocity_limits": "file"}, "velocity_limits must be 'urdf'"),
    ):
        with pytest.raises(TrajectoryError, match=match):
            PathSlowing(**kwargs)
    ur5 = get_model("ur5")
    assert np.array_equal(PathSlowing().law(ur5, 1e-3).v_max, ur5.velocity_limits)
    assert np.array_equal(PathSlowing(velocity_limits=2.0).law(ur5, 1e-3).v_max, np.full(6, 2.0))
    with pytest.raises(TrajectoryError, match="needs 1 or 6 positive values"):
        PathSlowing(velocity_limits=[1.0, 2.0]).law(ur5, 1e-3)
    with pytest.raises(TrajectoryError, match="needs joint velocity limits"):
        PathSlowing(velocity_limits=None).law(ur5, 1e-3)
    with pytest.raises(TrajectoryError, match="must be above min_singular_value"):
        PathSlowing(singular_value=1e-3).law(ur5, 1e-3)
    no_limits = PathSlowing(velocity_limits=np.inf, singular_value=0.05).law(ur5, 1e-3)
    assert no_limits.limited.size == 0
