"""The sampled loop: plant held between samples, encoder, delay, limits; the generic step()."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import cached_model

from isstrack_pin import load_robot
from isstrack_pin.control.interface import PositionFeedbackController
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.exceptions import (
    ConfigurationError,
    ControllerError,
    SampledLoopStiffnessWarning,
    SampledPeriodTooLongError,
    SimulationInterrupted,
)
from isstrack_pin.plants import ModelPlant
from isstrack_pin.simulation.continuous import simulate
from isstrack_pin.simulation.encoder import Encoder
from isstrack_pin.simulation.result import SimulationResult
from isstrack_pin.simulation.sample_and_hold import actuator_limits, simulate_sampled
from isstrack_pin.trajectories import PaperTrajectory

DATA = Path(__file__).resolve().parents[1] / "urdf"
Q0, P0 = [0.0, 0.0], [-1.0, 2.0]
GAINS = {"alpha": 0.1, "K_p": 6.0, "K_d": 10.0, "kappa": 1.0}


class _Filter(PositionFeedbackController):
    """ẋ = −a x + q (one state per joint), u = −x: a linear filter with a known solution."""

    def __init__(self, n: int, a: float = 2.0):
        self.nv = self.n_states = n
        self.a = a

    def reset(self, t0, q0, **initial):
        return self._begin_sampled(t0, q0, np.zeros(self.nv))

    def evaluate(self, t, q, x_c):
        return -x_c, -self.a * x_c + q


class _Constant(PositionFeedbackController):
    """u = const: an open-loop input (no state)."""

    def __init__(self, model, u):
        self.model, self.nv, self.n_states, self.u = model, model.nv, 0, np.asarray(u, float)

    def reset(self, t0, q0, **initial):
        return self._begin_sampled(t0, q0, np.zeros(0))

    def evaluate(self, t, q, x_c):
        return self.u.copy(), np.zeros(0)


def test_generic_step_is_second_order_in_the_period():
    """Heun with q linear between samples: for ẋ = −a x + sin t the error at t = 2 s falls
    by 4 when h halves; the exact solution is written here."""
    a = 2.0

    def exact(t):
        return (a * np.sin(t) - np.cos(t) + np.exp(-a * t)) / (1.0 + a * a)

    errors = []
    for h in (0.02, 0.01, 0.005):
        ctrl = _Filter(1, a)
        ctrl.reset(0.0, [0.0])
        for k in range(1, round(2.0 / h) + 1):
            ctrl.step(k * h, [np.sin(k * h)])
        errors.append(abs(ctrl.sampled_state[0] - exact(2.0)))
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.1)
    assert errors[1] / errors[2] == pytest.approx(4.0, rel=0.1)


def test_step_needs_reset_and_increasing_time():
    ctrl = _Filter(2)
    with pytest.raises(ControllerError, match="reset"):
        ctrl.step(0.0, [0.0, 0.0])
    ctrl.reset(0.0, [0.0, 0.0])
    ctrl.step(0.1, [0.0, 0.0])
    with pytest.raises(ControllerError, match="increasing"):
        ctrl.step(0.05, [0.0, 0.0])
    with pytest.raises(ConfigurationError):
        ctrl.step(0.2, [0.0])


def test_open_loop_run_equals_the_plant_driven_directly():
    """simulate_sampled holds u and δ over each period: the same as stepping the plant."""
    model = cached_model("urdf_arm")
    u, delta = np.array([1.0, -0.5]), np.array([0.3, 0.2])
    res = simulate_sampled(
        _Constant(model, u), q0=Q0, p0=P0, t_span=(0.0, 0.5), rate=200, disturbance=delta
    )
    plant = ModelPlant(model)
    plant.reset(Q0, np.linalg.solve(model.mass_matrix(Q0), P0))
    for _ in range(100):
        plant.step(u, 1.0 / 200, delta)
    np.testing.assert_allclose(res.q[-1], plant.q, atol=1e-14)
    np.testing.assert_allclose(res.t[[0, -1]], [0.0, 0.5])
    assert res.u_applied.shape == (101, 2)


def test_sampled_loop_converges_to_the_continuous_loop():
    """The sampled ISS loop approaches simulate's result as the rate grows."""
    model = cached_model("urdf_arm")
    t_eval = np.linspace(0.0, 3.0, 31)
    ref = simulate(
        ISSTrackingController(model, PaperTrajectory(), **GAINS),
        q0=Q0,
        p0=P0,
        t_span=(0.0, 3.0),
        t_eval=t_eval,
        rtol=1e-10,
        atol=1e-12,
    )
    errors = []
    for rate in (250.0, 500.0, 1000.0):
        res = simulate_sampled(
            ISSTrackingController(model, PaperTrajectory(), **GAINS),
            q0=Q0,
            p0=P0,
            t_span=(0.0, 3.0),
            rate=rate,
            record_rate=10.0,
        )
        np.testing.assert_allclose(res.t, t_eval, atol=1e-12)
        errors.append(np.abs(res.q - ref.q).max())
    assert errors[0] > 1.5 * errors[1] > 2.25 * errors[2]
    assert errors[2] < 0.05


def test_encoder_counts_noise_and_delay_reach_the_controller():
    model = cached_model("urdf_arm")
    counts = 2**12
    res = simulate_sampled(
        _Constant(model, [0.0, 0.0]),
        q0=Q0,
        p0=P0,
        t_span=(0.0, 0.1),
        rate=100,
        encoder_counts=counts,
        delay=2,
    )
    step = 2 * np.pi / counts
    q_m = res.q_measured
    np.testing.assert_allclose(q_m / step, np.round(q_m / step), atol=1e-9)
    np.testing.assert_allclose(q_m[2:], np.round(res.q[:-2] / step) * step, atol=1e-15)
    np.testing.assert_allclose(q_m[:2], np.round(res.q[[0, 0]] / step) * step, atol=1e-15)
    noisy = simulate_sampled(
        _Constant(model, [0.0, 0.0]), q0=Q0, p0=P0, t_span=(0.0, 1.0), rate=1000, noise_std=1e-3
    )
    err = noisy.q_measured - noisy.q
    assert err.std() == pytest.approx(1e-3, rel=0.1)
    with pytest.raises(ConfigurationError):
        Encoder(2, delay=-1)
    with pytest.raises(ConfigurationError):
        Encoder.from_counts(2, 0)


def test_actuator_limits_clip_the_held_torque_and_count_samples():
    model = cached_model("urdf_arm")
    res = simulate_sampled(
        _Constant(model, [5.0, -0.5]),
        q0=Q0,
        p0=P0,
        t_span=(0.0, 0.2),
        rate=100,
        torque_limits=[2.0, 1.0],
    )
    np.testing.assert_allclose(res.u_applied, np.tile([2.0, -0.5], (21, 1)))
    np.testing.assert_allclose(res.u, np.tile([5.0, -0.5], (21, 1)))
    assert res.meta["saturated_samples"] == 21
    panda = cached_model("panda")
    np.testing.assert_allclose(actuator_limits(panda, "urdf"), [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(actuator_limits(model, "urdf"), [500.0, 500.0])
    no_effort = load_robot(
        (DATA / "two_link_vertical.urdf").read_text().replace('effort="500"', 'effort="0"')
    )
    with pytest.raises(ConfigurationError, match="no positive effort"):
        actuator_limits(no_effort, "urdf")
    with pytest.raises(ConfigurationError):
        actuator_limits(model, [1.0, -1.0])


def test_sampled_result_round_trips_through_csv(tmp_path):
    model = cached_model("urdf_arm")
    res = simulate_sampled(
        ISSTrackingController(model, PaperTrajectory(), **GAINS),
        q0=Q0,
        p0=P0,
        t_span=(0.0, 0.2),
        rate=500,
        record_rate=100,
    )
    back = SimulationResult.from_csv(res.to_csv(tmp_path / "run.csv"))
    np.testing.assert_allclose(back.u_applied, res.u_applied)
    np.testing.assert_allclose(back.q_measured, res.q_measured)
    np.testing.assert_allclose(back.W, res.W)
    # W = H_o + H̃_e with H_o from the plant's true momentum p = T⁻¹(q)q̇ at each sample
    assert res.W[0] == pytest.approx(12.016914655619729, rel=1e-12)


def test_bad_arguments_are_configuration_errors():
    model = cached_model("urdf_arm")
    ctrl = ISSTrackingController(model, PaperTrajectory(), **GAINS)
    for kwargs in (
        {"rate": 0.0},
        {"rate": 1.0, "t_span": (0.0, 0.1)},
        {"t_span": (1.0, 0.0)},
        {"encoder": Encoder(2), "noise_std": 1e-3},
        {"plant": "mujoco"},
        {"torque_limits": "effort"},
    ):
        with pytest.raises(ConfigurationError):
            simulate_sampled(ctrl, q0=Q0, p0=P0, **{"t_span": (0.0, 0.1), **kwargs})


def test_ctrl_c_keeps_the_samples_computed_so_far():
    model = cached_model("urdf_arm")

    def interrupt(t, q, jumped):
        if t >= 0.05:
            raise KeyboardInterrupt

    with pytest.raises(SimulationInterrupted) as info:
        simulate_sampled(
            ISSTrackingController(model, PaperTrajectory(), **GAINS),
            q0=Q0,
            p0=P0,
            t_span=(0.0, 1.0),
            rate=100,
            callback=interrupt,
        )
    partial = info.value.partial
    assert partial.meta["partial"] is True
    np.testing.assert_allclose(partial.t, np.arange(6) / 100.0, atol=1e-12)
    assert partial.W[0] == pytest.approx(12.016914655619729, rel=1e-12)


def test_ctrl_c_inside_a_c_extension_is_still_an_interrupt():
    """numba's dispatcher reports a Ctrl-C that arrives inside it as a SystemError whose
    context is the KeyboardInterrupt: that is an interruption too; other SystemErrors pass."""
    model = cached_model("urdf_arm")

    def interrupt_in_c(t, q, jumped):
        if t >= 0.02:
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as exc:
                raise SystemError("returned a result with an exception set") from exc

    def broken(t, q, jumped):
        raise SystemError("a real internal error")

    for run in (simulate_sampled, simulate):
        kwargs = {"rate": 100} if run is simulate_sampled else {}
        with pytest.raises(SimulationInterrupted) as info:
            run(
                ISSTrackingController(model, PaperTrajectory(), **GAINS),
                q0=Q0,
                p0=P0,
                t_span=(0.0, 1.0),
                callback=interrupt_in_c,
                **kwargs,
            )
        assert info.value.partial.meta["partial"] is True
        with pytest.raises(SystemError, match="real internal"):
            run(
                ISSTrackingController(model, PaperTrajectory(), **GAINS),
                q0=Q0,
                p0=P0,
                t_span=(0.0, 1.0),
                callback=broken,
                **kwargs,
            )


@pytest.mark.parametrize(
    ("scheme", "message"),
    [
        ("heun", r"sample period h = 0\.1 s is too long for κ = 5"),
        # the exponential scheme is not limited by κ: the position loop K_p is (ωh ≈ 2.4)
        ("exponential", r"sample period h = 0\.1 s: .* is dominated by K_p"),
    ],
)
def test_a_plant_blown_up_by_a_long_period_names_the_period(scheme, message):
    """At 10 Hz Panda's loop diverges in the plant before the controller sees a runaway: the
    error still says that the sample period is too long, and for what, not just
    'non-finite'."""
    from isstrack_pin.trajectories import SinusoidTrajectory

    panda = cached_model("panda")
    center = panda.neutral()
    ctrl = ISSTrackingController(
        panda, SinusoidTrajectory(center, 0.3, 0.25), kappa=5.0, sampled_scheme=scheme
    )
    with (
        pytest.warns(SampledLoopStiffnessWarning),
        pytest.raises(SampledPeriodTooLongError, match=message),
    ):
        simulate_sampled(ctrl, q0=center + 0.2, p0=np.zeros(7), t_span=(0.0, 1.0), rate=10)


def test_max_samples_bounds_rate_times_duration():
    """A control rate of 1e9 Hz is refused before the loop starts; None lifts the bound."""
    model = cached_model("two_link_vertical")
    ctrl = ISSTrackingController(model, PaperTrajectory(), **GAINS)
    run = {"q0": Q0, "p0": P0, "t_span": (0.0, 0.02)}
    with pytest.raises(ConfigurationError, match=r"1e\+09 Hz × 0\.02 s = 2e\+07 control samples"):
        simulate_sampled(ctrl, rate=1e9, **run)
    with pytest.raises(ConfigurationError, match="more than max_samples = 19"):
        simulate_sampled(ctrl, rate=1000.0, max_samples=19, **run)
    assert len(simulate_sampled(ctrl, rate=1000.0, max_samples=20, **run).t) == 21
    assert len(simulate_sampled(ctrl, rate=1000.0, max_samples=None, **run).t) == 21
    with pytest.raises(ConfigurationError, match=r"2e\+07 output samples"):
        simulate(ctrl, sample_rate=1e9, **run)
    with pytest.raises(ConfigurationError, match="20 output samples, more than max_samples = 19"):
        simulate(ctrl, sample_rate=1000.0, max_samples=19, **run)
    assert len(simulate(ctrl, sample_rate=1000.0, max_samples=None, **run).t) >= 21
    assert len(simulate(ctrl, t_eval=np.linspace(0, 0.02, 50), max_samples=1, **run).t) >= 50


def test_the_plant_receives_the_clipped_torque():
    """The plant's final state equals a ModelPlant stepped here with the clipped torque, to
    1e-14: a demand of [5, −3] against limits [2, 1] is [2, −1] on both sides of the limits
    (and the unclipped demand would leave the plant elsewhere)."""
    model = cached_model("urdf_arm")
    res = simulate_sampled(
        _Constant(model, [5.0, -3.0]),
        q0=Q0,
        p0=P0,
        t_span=(0.0, 0.2),
        rate=100,
        torque_limits=[2.0, 1.0],
    )
    q0 = np.array(Q0)
    finals = {}
    for label, u in (("clipped", [2.0, -1.0]), ("demand", [5.0, -3.0])):
        plant = ModelPlant(model)
        plant.reset(q0, np.linalg.solve(model.mass_matrix(q0), np.array(P0)))
        for _ in range(20):
            plant.step(np.array(u), 0.01)
        finals[label] = (plant.q, plant.v)
    np.testing.assert_allclose(res.q[-1], finals["clipped"][0], rtol=0, atol=1e-14)
    np.testing.assert_allclose(res.qdot[-1], finals["clipped"][1], rtol=0, atol=1e-14)
    assert np.abs(finals["demand"][0] - finals["clipped"][0]).max() > 1e-3
