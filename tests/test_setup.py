"""The one setup object of the closed-loop simulators (simulation/setup.py): what it checks,
what it holds, and that ``simulate``, ``simulate_fixed_step`` and ``simulate_sampled`` all
go through it (the same argument gives the same error in each; none of them imports
another simulator's private helpers)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from conftest import cached_model, random_chain

import isstrack_pin.simulation as simulation_package
from isstrack_pin.control.baselines import FilteredQuantityController, VelocityOracleController
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.exceptions import ConfigurationError
from isstrack_pin.simulation.continuous import simulate
from isstrack_pin.simulation.fixed_step import simulate_fixed_step
from isstrack_pin.simulation.sample_and_hold import simulate_sampled
from isstrack_pin.simulation.setup import RunSetup, as_signal
from isstrack_pin.trajectories import PaperTrajectory

SIMULATORS = {
    "continuous": simulate,
    "fixed-step": simulate_fixed_step,
    "sampled": lambda c, **kw: simulate_sampled(c, rate=100.0, **kw),
}
GOOD = dict(q0=np.zeros(2), p0=np.zeros(2), t_span=(0.0, 0.05))


@pytest.fixture(scope="module")
def arm():
    return cached_model("two_link_vertical")


def filtered(model):
    return FilteredQuantityController(model, PaperTrajectory())


@pytest.mark.parametrize("name", SIMULATORS)
@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (dict(q0=np.zeros(3)), "q0"),
        (dict(p0=[np.nan, 0.0]), "p0"),
        (dict(t_span=(1.0, 1.0)), "t_span must be finite with t_end > t0"),
        (dict(t_span=(0.0, np.inf)), "t_span must be finite with t_end > t0"),
        (dict(disturbance=lambda t: np.zeros(3)), r"disturbance\(t\)"),
        (dict(disturbance=[1.0, 2.0, 3.0]), "disturbance"),
        (dict(oracle_velocity=True), "takes no velocity"),
    ],
)
def test_every_simulator_refuses_the_same_argument_with_the_same_error(arm, name, bad, message):
    with pytest.raises(ConfigurationError, match=message):
        SIMULATORS[name](filtered(arm), **{**GOOD, **bad})


@pytest.mark.parametrize("name", SIMULATORS)
def test_every_simulator_checks_the_controller_against_the_plant(arm, name):
    other = random_chain(3, 3)
    with pytest.raises(ConfigurationError, match="the controller has 2 joints, the plant 3"):
        SIMULATORS[name](filtered(arm), **{**GOOD, "q0": np.zeros(3)}, plant=other)
    oracle = VelocityOracleController(arm, PaperTrajectory())
    with pytest.raises(ConfigurationError, match="pass oracle_velocity=True"):
        SIMULATORS[name](oracle, **GOOD)


@pytest.mark.parametrize("name", ["continuous", "fixed-step"])
def test_continuous_time_refuses_torque_limits_the_sampled_loop_accepts(arm, name):
    ctrl = ISSTrackingController(arm, PaperTrajectory(), torque_limits=[50.0, 50.0])
    with pytest.raises(ConfigurationError, match="torque_limits act in its sampled step"):
        SIMULATORS[name](ctrl, **GOOD)
    res = SIMULATORS["sampled"](ctrl, **GOOD)
    assert res.t[-1] == pytest.approx(0.05)


@pytest.mark.parametrize("name", SIMULATORS)
def test_every_simulator_resets_the_controller_with_controller_init(arm, name):
    """[17]'s filter state z₃ enters τ = … − z₃ at once: starting it at x0 shifts u(t0) by
    −G0⁻¹x0 in every simulator."""
    x0 = np.array([5.0, -5.0])
    base = SIMULATORS[name](filtered(arm), **GOOD)
    shifted = SIMULATORS[name](filtered(arm), **GOOD, controller_init={"x0": x0})
    expected = np.linalg.solve(arm.input_matrix(GOOD["q0"]), -x0)
    np.testing.assert_allclose(shifted.u[0] - base.u[0], expected, rtol=1e-12, atol=1e-12)


def test_noise_is_checked_by_both_continuous_time_simulators(arm):
    for name in ("continuous", "fixed-step"):
        with pytest.raises(ConfigurationError, match=r"noise\(t\)"):
            SIMULATORS[name](filtered(arm), **GOOD, noise=lambda t: np.zeros(1))


def test_validate_holds_the_checked_arguments(arm):
    ctrl = filtered(arm)
    calls = []

    def delta(t):
        calls.append(t)
        return np.array([t, 2.0 * t])

    setup = RunSetup.validate(
        ctrl,
        arm,
        q0=[0.1, 0.2],
        p0=(1, 2),
        t_span=(0.5, 2),
        disturbance=delta,
        controller_init={"x0": np.ones(2)},
        max_jumps=7.0,
    )
    assert calls == [0.5]  # a callable is checked once, at t0
    assert setup.n == 2 and setup.t0 == 0.5 and setup.t1 == 2.0 and setup.max_jumps == 7
    np.testing.assert_array_equal(setup.q0, [0.1, 0.2])
    assert setup.p0.dtype == np.float64 and setup.noise is None and setup.oracle is False
    np.testing.assert_array_equal(setup.disturbance(1.5), [1.5, 3.0])
    assert dict(setup.controller_init).keys() == {"x0"}
    with pytest.raises(ConfigurationError, match="max_jumps must be non-negative"):
        RunSetup.validate(ctrl, arm, **GOOD, max_jumps=-1)
    oracle = VelocityOracleController(arm, PaperTrajectory())
    assert RunSetup.validate(oracle, arm, **GOOD, oracle_velocity=True).oracle is True


def test_as_signal_constants_callables_and_nothing():
    assert as_signal(None, 2, "d", 0.0) is None
    assert as_signal([0.0, 0.0], 2, "d", 0.0) is None  # a zero constant adds nothing
    const = as_signal([1.0, -1.0], 2, "d", 0.0)
    np.testing.assert_array_equal(const(3.0), [1.0, -1.0])
    f = as_signal(lambda t: [t, 0], 2, "d", 0.0)
    out = f(2.0)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [2.0, 0.0])
    with pytest.raises(ConfigurationError, match=r"d\(t\)"):
        as_signal(lambda t: [np.nan, 0.0], 2, "d", 0.0)


def test_no_simulator_imports_a_private_name_of_another_module():
    """The simulators share :mod:`isstrack_pin.simulation.setup`, not each other's helpers."""
    root = Path(simulation_package.__file__).parent
    found = []
    for path in sorted(root.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (
                node.level or "isstrack_pin" in str(node.module)
            ):
                found += [f"{path.name}: {a.name}" for a in node.names if a.name.startswith("_")]
    assert found == []
