"""The exponential sampled-data scheme (control/exponential.py): its coefficients against
independent forms, the ETD2RK step's order on a closed form, its stability factor, and the
library's own loop stable at every κ at a long period (sampled_scheme="exponential")."""

from __future__ import annotations

import math
import os
import warnings
from fractions import Fraction

import numpy as np
import pybullet_data
import pytest
from conftest import SLIDER  # the 1-DOF slider, M = 0.01 kg
from scipy.linalg import expm

from isstrack_pin import (
    ISSTrackingController,
    ModelPlant,
    SinusoidTrajectory,
    load_robot,
    simulate,
    simulate_sampled,
)
from isstrack_pin.control.exponential import (
    etd2_step,
    etd_coefficients,
    fast_hold_weights,
    fast_mode_sum,
)


def exact_phi(z: float, j: int) -> float:
    """φ_j(−z) = Σ (−z)ᵏ/(k + j)!, summed in exact rationals."""
    Z = Fraction(z)
    return float(sum((-Z) ** k / math.factorial(k + j) for k in range(60)))


@pytest.mark.parametrize("z", [1e-8, 1e-3, 0.0999, 0.1001, 0.7, 2.0, 9.0])
def test_etd_coefficients_are_the_phi_functions(z):
    e, phi1, phi2 = etd_coefficients(np.array([z]))
    assert e[0] == pytest.approx(math.exp(-z), rel=1e-15)
    assert phi1[0] == pytest.approx(exact_phi(z, 1), rel=1e-13)
    assert phi2[0] == pytest.approx(exact_phi(z, 2), rel=1e-13)


@pytest.mark.parametrize("z", [1e-4, 0.05, 0.0999, 0.1001, 0.5, 3.0, 40.0])
def test_fast_hold_weights_average_the_fast_subsystem(z):
    # r(z) = [exp(zA)(1, 1)]_1 by scipy's matrix exponential, independently of the closed form
    A = np.array([[0.0, -1.0], [1.0, -1.0]])
    r = expm(z * A)[0].sum()
    assert fast_mode_sum(z) == pytest.approx(r, abs=1e-14)
    c, h = 3.0, z / 3.0
    w = fast_hold_weights(np.array([c]), h)[0]
    # c − (1 − r)/h, to the closed form's own cancellation error (≈ 1e-16 c/z²·z)
    assert w == pytest.approx(c - (1.0 - r) / h, rel=1e-9 if z > 0.01 else 1e-4)
    assert 0.0 <= w < c  # the held damping (1 − r)/h is positive and below c


def test_the_update_factor_on_a_stiff_mode_is_in_zero_one_for_every_z():
    # ẋ = −λx alone (N = 0): one step multiplies x by e^{−z}, z = hλ, where Heun's rule gives
    # 1 − z + z²/2 (> 1 beyond z = 2)
    for z in np.logspace(-3, 6, 40):
        x = etd2_step(np.ones(1), -np.ones(1) * z, lambda a, z=z: -z * a, np.array([z]),
                      np.eye(1), np.eye(1), 1.0)  # fmt: skip
        assert 0.0 <= x[0] <= 1.0 and x[0] == pytest.approx(math.exp(-z), rel=1e-12, abs=1e-300)


def test_etd2_is_second_order_on_a_closed_form():
    # ẋ = −Lx + N(t, x), L = diag(50, 2), N = (sin t, x₁ x₂ / 10): against a 1e-13 solution
    from scipy.integrate import solve_ivp

    L = np.array([50.0, 2.0])
    f = lambda t, x: -L * x + np.array([math.sin(t), x[0] * x[1] / 10.0])  # noqa: E731
    x0, t1 = np.array([1.0, -0.5]), 1.0
    ref = solve_ivp(f, (0.0, t1), x0, method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
    errors = []
    for steps in (20, 40, 80, 160):
        h, x = t1 / steps, x0.copy()
        for k in range(steps):
            t = k * h
            x = etd2_step(x, f(t, x), lambda a, t=t, h=h: f(t + h, a), L, np.eye(2), np.eye(2), h)
        errors.append(np.max(np.abs(x - ref)))
    ratios = [errors[i] / errors[i + 1] for i in range(3)]
    assert all(3.6 < r < 4.4 for r in ratios), ratios  # ×¼ per halving


def run_slider(kappa, scheme, rate=100.0):
    robot = load_robot(SLIDER)
    ref = SinusoidTrajectory(np.zeros(1), amplitude=0.1, frequency=0.5)
    ctrl = ISSTrackingController(
        robot, ref, alpha=0.1, K_p=6.0, K_d=1.0, kappa=kappa, sampled_scheme=scheme
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate_sampled(
            ctrl, q0=np.array([0.05]), p0=np.zeros(1), t_span=(0.0, 3.0), rate=rate,
            plant=ModelPlant(robot, integrator="rk4", substeps=20),
            controller_init={"phi0": 0.2 * kappa},
        )  # fmt: skip


@pytest.mark.parametrize("kappa", [1.0, 10.0, 100.0, 1e3, 1e4])
def test_the_exponential_loop_tracks_at_every_kappa_at_100_hz(kappa):
    # z = h φ λ_max(T) from 0.02 to 200; Heun's loop diverges from z = 2 (κ = 100) on
    res = run_slider(kappa, "exponential")
    assert res.qe_norm[-1] < 2e-3  # 5.8e-5 at κ = 1 … 1.4e-3 at κ = 1e4


def test_heun_diverges_there_and_says_so():
    from isstrack_pin.exceptions import SampledPeriodTooLongError

    with pytest.raises(SampledPeriodTooLongError):
        run_slider(100.0, "heun")


def test_a_bad_scheme_name_is_an_error():
    from isstrack_pin.exceptions import ControllerError

    with pytest.raises(ControllerError, match="sampled_scheme must be one of"):
        run_slider(1.0, "trapezoid")


def _kuka():
    """pybullet_data's KUKA iiwa (a stiff, damped arm), a bent centre and a 0.25 Hz sinusoid."""
    robot = load_robot(os.path.join(pybullet_data.getDataPath(), "kuka_iiwa/model.urdf"))
    q_c = robot.neutral()
    q_c[1], q_c[3] = 0.5, -1.0
    return robot, q_c, SinusoidTrajectory(q_c, amplitude=0.3, frequency=0.25)


@pytest.mark.parametrize("kappa", [5.0, 20.0])
def test_kuka_iiwa_at_100_hz_follows_the_continuous_loop(kappa):
    # the case: 100 Hz against a plant stepped at 1 kHz (semi-implicit Euler); the URDF's
    # damping 0.5 on a 9.5e-4 inertia gives h·λ_max(D) ≈ 5.6, Heun's loop diverges at κ = 5
    robot, q_c, ref = _kuka()

    def ctrl():
        return ISSTrackingController(
            robot, ref, alpha=0.1, K_p=6.0, K_d=10.0, kappa=kappa, sampled_scheme="exponential"
        )

    q0, p0 = q_c + 0.1, np.zeros(robot.nv)
    cont = simulate(ctrl(), q0=q0, p0=p0, t_span=(0.0, 3.0)).qe_norm[-1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = simulate_sampled(
            ctrl(), q0=q0, p0=p0, t_span=(0.0, 3.0), rate=100.0,
            plant=ModelPlant(robot, integrator="semi-implicit-euler", substeps=10),
        )  # fmt: skip
    assert res.qe_norm[-1] < 2.0 * cont  # 0.0171 vs 0.0166 (κ = 5), 0.0355 vs 0.0339 (κ = 20)


@pytest.mark.parametrize("kappa", [5.0, 100.0])
def test_w_does_not_increase_across_samples_on_the_stiff_kuka_at_100_hz(kappa):
    # the storage function W = H_o + H̃_e (40) of the closed loop, from the plant's true state,
    # at each sample of a 100 Hz loop (RK4 plant at 5 kHz): non-increasing from the second
    # sample on (the first period runs before the observer's first update), as Proposition 4
    # gives in continuous time; z = hφλ_max(T) ≈ 3.3 at κ = 5 and 66 at κ = 100
    robot, q_c, ref = _kuka()
    ctrl = ISSTrackingController(robot, ref, kappa=kappa)
    res = simulate_sampled(
        ctrl, q0=q_c + 0.1, p0=np.zeros(robot.nv), t_span=(0.0, 3.0), rate=100.0,
        plant=ModelPlant(robot, integrator="rk4", substeps=20), record_rate=100.0,
    )  # fmt: skip
    W = res.W
    assert W.size == 301 and W[-1] < 0.02 * W[0]
    assert np.all(np.diff(W[1:]) <= 1e-12 * W[1:-1]), np.max(np.diff(W[1:]) / W[1:-1])
