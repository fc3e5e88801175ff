"""The whole-loop stiffness ζ (control/stiffness.py) and the loop-health monitor of the
sampled step, against a closed form and against the library's own loop run across the
limit, one gain at a time, on a 1-DOF slider (M = m, T = m^{-1/2}, no gravity)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from conftest import SLIDER
from conftest import SLIDER_MASS as MASS

from isstrack_pin import ISSTrackingController, SinusoidTrajectory, load_robot, simulate_sampled
from isstrack_pin.control.gains import TrackingGains
from isstrack_pin.control.sampled_step import GAP_THRESHOLD
from isstrack_pin.control.stiffness import min_control_rate
from isstrack_pin.exceptions import (
    SampledLoopHealthWarning,
    SampledLoopStiffnessWarning,
    SampledPeriodTooLongError,
)
from isstrack_pin.plants.model_plant import ModelPlant

H = 0.01  # a 100 Hz loop


@pytest.fixture(scope="module")
def slider():
    return load_robot(SLIDER)


def run(robot, alpha, K_p, K_d, kappa=0.5, t_end=3.0, scheme="exponential"):
    """The 100 Hz loop against an RK4 plant sub-stepped 20 times: (controller, result or the
    error, the library's warnings)."""
    ref = SinusoidTrajectory(np.zeros(1), amplitude=0.1, frequency=0.5)
    ctrl = ISSTrackingController(
        robot, ref, alpha=alpha, K_p=K_p, K_d=K_d, kappa=kappa, sampled_scheme=scheme
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = simulate_sampled(
                ctrl, q0=np.array([0.05]), p0=np.zeros(1), t_span=(0.0, t_end), rate=1 / H,
                plant=ModelPlant(robot, integrator="rk4", substeps=20),
            )  # fmt: skip
        except SampledPeriodTooLongError as exc:
            out = exc
    return ctrl, out, [w for w in caught if issubclass(w.category, Warning)]


def test_loop_rates_are_the_closed_form_of_the_slider(slider):
    alpha, K_p, K_d = 0.2, 7.0, 3.0
    ctrl, _res, _ = run(slider, alpha, K_p, K_d, t_end=0.05)
    lam_T, phi = 1.0 / math.sqrt(MASS), ctrl.phi
    rates = ctrl.loop_rates(np.array([0.0]))
    shaping = 1.0 + alpha**2 * K_p
    assert rates.observer == pytest.approx(phi * lam_T * shaping, rel=1e-12)
    assert rates.K_d == pytest.approx(K_d * shaping, rel=1e-12)
    assert rates.alpha_K_p == pytest.approx(2 * alpha * K_p * lam_T, rel=1e-12)
    assert rates.K_p == pytest.approx(lam_T * math.sqrt(2 * K_p), rel=1e-12)
    assert rates.damping == 0.0
    # the record's ζ is h times the same rates (the slider's T does not depend on q); the
    # exponential scheme (the default) treats φ and the damping exactly: they leave ζ
    assert ctrl.last.loop_stiffness == pytest.approx(H * rates.tracking_total, rel=1e-12)
    heun, _, _ = run(slider, alpha, K_p, K_d, t_end=0.05, scheme="heun")
    assert heun.last.loop_stiffness == pytest.approx(H * heun.loop_rates(np.zeros(1)).total)


@pytest.mark.parametrize(
    ("gains", "name", "words"),
    [((0.01, 1.0, 140.0), "K_d", "K_d"), ((0.3, 23.0, 5.0), "alpha_K_p", "α·K_p")],
)
def test_below_the_limit_the_loop_tracks(slider, gains, name, words):
    ctrl, res, caught = run(slider, *gains)
    assert not isinstance(res, Exception)
    assert res.qe_norm[-1] < 1e-4  # the continuous loop's order (7.9e-6, 5.8e-6)
    assert ctrl.loop_rates(np.zeros(1)).dominant == name
    assert not [w for w in caught if w.category is SampledLoopHealthWarning]
    assert ctrl.last.prediction_gap < 0.01


@pytest.mark.parametrize(
    ("gains", "words"), [((0.01, 1.0, 300.0), "K_d"), ((0.3, 40.0, 5.0), "α·K_p")]
)
def test_beyond_the_limit_the_library_warns_then_raises_naming_the_gain(slider, gains, words):
    _ctrl, res, caught = run(slider, *gains)
    assert isinstance(res, SampledPeriodTooLongError)  # never a result at |q_e| ~ 1e100
    assert f"dominated by {words}" in str(res)
    stiff = [w for w in caught if w.category is SampledLoopStiffnessWarning]
    assert stiff and f"dominated by {words}" in str(stiff[0].message)


def test_the_monitor_warns_when_the_loop_stops_resolving_the_motion(slider):
    # ζ = 2.2 (K_d): the loop neither diverges nor follows (|q_e(3)| 4e-3 against 8e-6)
    ctrl, res, caught = run(slider, 0.01, 1.0, 200.0)
    assert not isinstance(res, Exception) and res.qe_norm[-1] > 1e-3
    health = [w for w in caught if w.category is SampledLoopHealthWarning]
    assert len(health) == 1
    assert "h = 0.01 s" in str(health[0].message) and "K_d" in str(health[0].message)
    assert ctrl.sampled.memory.gap > GAP_THRESHOLD


def test_a_healthy_arm_loop_has_a_small_gap_and_no_warning():
    robot = load_robot("panda")
    q_c = robot.neutral()
    q_c[3] = -2.0
    ref = SinusoidTrajectory(q_c, amplitude=0.3, frequency=0.25)
    ctrl = ISSTrackingController(robot, ref, alpha=0.1, K_p=6.0, K_d=10.0, kappa=5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SampledLoopHealthWarning)
        warnings.simplefilter("error", SampledLoopStiffnessWarning)
        simulate_sampled(ctrl, q0=q_c + 0.05, p0=np.zeros(7), t_span=(0.0, 1.0), rate=1000.0)
    # the averaged gap: 0.11 at most after the first 0.2 s, 0.3 in the observer's transient
    assert 0.0 < ctrl.sampled.memory.gap < 0.2
    assert 0.0 < ctrl.last.loop_stiffness < 0.5


def test_min_control_rate_is_the_slider_closed_form(slider):
    # λ_max(T) = 10: K_p term 10·√(2·6) = 34.6 1/s dominates α·K_p (12) and K_d (10.6)
    rate, term = min_control_rate(slider, TrackingGains.create(1, 0.1, 6.0, 10.0, 1.0))
    assert term == "K_p" and rate == pytest.approx(10.0 * math.sqrt(12.0) / 1.5, rel=1e-12)
    rate, term = min_control_rate(slider, TrackingGains.create(1, 0.1, 1.0, 300.0, 1.0))
    assert term == "K_d" and rate == pytest.approx(300.0 * 1.01 / 1.5, rel=1e-12)
