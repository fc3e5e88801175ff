"""The closed loop's flow in one compiled call (isstrack_pin.simulation.one_call_flow): where
it applies, that it is checked against the general right-hand side before it is used, and
that a run with it equals a run without it. Its agreement with the general right-hand side
at random states of every example robot is the twin table's row (tests/test_twins.py)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import count_calls

from isstrack_pin import ISSTrackingController, SinusoidTrajectory, load_robot, simulate
from isstrack_pin import kernels as _kernels
from isstrack_pin.simulation import continuous
from isstrack_pin.simulation.continuous import _ClosedLoop
from isstrack_pin.simulation.one_call_flow import one_call_flow
from isstrack_pin.simulation.setup import RunSetup
from isstrack_pin.studies.paper import run_paper


def _setup(model, **kwargs):
    n = model.nv
    traj = SinusoidTrajectory(model.neutral(), 0.3, 0.25, phase=np.linspace(0, np.pi, n))
    ctrl = ISSTrackingController(model, traj, kappa=5.0)
    q0 = traj.evaluate(0.0)[0] + 0.1
    setup = RunSetup.validate(
        ctrl, kwargs.pop("plant", model), q0=q0, p0=np.zeros(n), t_span=(0.0, 1.0), **kwargs
    )  # fmt: skip
    ctrl.reset(0.0, q0)
    y0 = np.concatenate([q0, np.linspace(-0.5, 0.5, n), np.zeros(n)])
    return setup, _ClosedLoop(setup), y0


def test_a_run_with_the_one_call_flow_equals_one_without(monkeypatch):
    assert _kernels.compiled()  # (loaded: the kernels' stubs are replaced before the spy)
    calls = count_calls(monkeypatch, _kernels, "closed_loop_kernel")
    fast = run_paper(kappa=0.5, t_end=4.0, disturbance=(0.3, -0.2))
    # every right-hand side took the one call but the first of each solver (the start and
    # after each jump, at a q whose geometry the controller has), and the set-up check made one
    restarts = 1 + np.unique(fast.jump_times).size
    assert len(calls) == fast.meta["n_rhs"] - restarts + 1
    monkeypatch.setattr(continuous, "one_call_flow", lambda *args: None)
    calls.clear()
    general = run_paper(kappa=0.5, t_end=4.0, disturbance=(0.3, -0.2))
    assert not calls
    assert general.meta["n_rhs"] == fast.meta["n_rhs"]
    assert general.jump_times.size == fast.jump_times.size > 0
    for key in ("q", "qdot", "p_hat", "phi", "u", "W"):
        a, b = getattr(fast, key), getattr(general, key)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-11 * max(1.0, np.abs(b).max()))


def test_it_applies_to_the_controllers_own_model_without_noise():
    model = load_robot("panda")
    setup, loop, y0 = _setup(model)
    assert one_call_flow(setup, loop.general_rhs, y0) is not None
    setup, loop, y0 = _setup(model, noise=lambda t: np.full(model.nv, 1e-4))
    assert one_call_flow(setup, loop.general_rhs, y0) is None, "noise: the general path"
    setup, loop, y0 = _setup(model, plant=load_robot("panda", damping=0.1))
    assert one_call_flow(setup, loop.general_rhs, y0) is None, "another plant: its own ABA"


def test_a_model_whose_dynamics_are_not_its_terms_keeps_the_general_path(monkeypatch):
    """The set-up check bites: a plant model whose forward dynamics differ from M⁻¹(τ − Cq̇ −
    ∇V) of its terms by 1e-6 is not given the one-call flow."""
    model = load_robot("ur5")
    setup, loop, y0 = _setup(model)
    aba = model._forward_dynamics
    monkeypatch.setattr(model, "_forward_dynamics", lambda *args: aba(*args) + 1e-6)
    assert one_call_flow(setup, loop.general_rhs, y0) is None


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_state_the_kernel_cannot_answer_goes_to_the_general_path():
    model = load_robot("ur5")
    setup, loop, y0 = _setup(model)
    flow = one_call_flow(setup, loop.general_rhs, y0)
    assert flow is not None
    bad = y0.copy()
    bad[1] = np.nan
    assert flow(0.0, bad) is None
    bad = y0.copy()
    bad[model.nv + 2] = np.inf  # a finite M, a non-finite q̇: ẏ is not finite
    assert flow(0.0, bad) is None


def test_simulate_uses_it_on_an_example_robot(monkeypatch):
    seen = []
    real = continuous.one_call_flow

    def spy(*args):
        seen.append(real(*args))
        return seen[-1]

    monkeypatch.setattr(continuous, "one_call_flow", spy)
    model = load_robot("ur5")
    ctrl = ISSTrackingController(
        model, SinusoidTrajectory(model.neutral(), 0.2, 0.3), kappa=5.0
    )  # fmt: skip
    simulate(ctrl, q0=model.neutral(), p0=np.zeros(model.nv), t_span=(0.0, 0.2))
    assert len(seen) == 1 and seen[0] is not None


def test_the_kept_geometries_stay_right_while_their_arrays_are_reused():
    """The flow writes two sets of arrays in turn and the controller keeps each as a pending
    geometry: asked for, it equals geometry_at's; once its arrays are written again (or a
    call fails half-way through them), the controller no longer has it."""
    from isstrack_pin.geometry.tree_geometry import geometry_at

    model = load_robot("panda")
    setup, loop, y0 = _setup(model)
    flow = one_call_flow(setup, loop.general_rhs, y0)
    ctrl, n = setup.controller, model.nv
    rng = np.random.default_rng(4)
    states = [np.concatenate([y0[:n] + 0.1 * rng.standard_normal(n), y0[n:]]) for _ in range(4)]
    keys = [y[:n].tobytes() for y in states]
    for y in states[:2]:
        assert flow(0.1, y) is not None
    assert ctrl.has_geometry(keys[0]) and ctrl.has_geometry(keys[1])
    g0 = ctrl.geometry(states[0][:n].copy())  # materialised: copies of its arrays
    assert flow(0.2, states[2]) is not None  # writes the arrays g0 came from
    want = geometry_at(model, states[0][:n].copy())
    for key in ("T", "T_inv", "dT_inv", "eigenvalues"):
        np.testing.assert_allclose(getattr(g0, key), getattr(want, key), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(g0.terms.q, states[0][:n])
    assert not ctrl.has_geometry(keys[1]), "its arrays were written again: forgotten"
    assert flow(0.3, states[3]) is not None  # the other set: both kept ones are pending
    assert ctrl.has_geometry(keys[2]) and ctrl.has_geometry(keys[3])
    bad = states[3].copy()
    bad[0] = np.nan
    assert flow(0.4, bad) is None  # writes the arrays of states[2]'s geometry, then fails
    assert not ctrl.has_geometry(keys[2]), "a failed call's arrays: that geometry forgotten"
    for y in (states[2], states[3]):  # computed anew, and the other one intact
        got, want = ctrl.geometry(y[:n].copy()), geometry_at(model, y[:n].copy())
        np.testing.assert_allclose(got.T, want.T, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.dT_inv, want.dT_inv, rtol=0, atol=1e-12)


def test_a_strided_disturbance_does_not_make_numba_compile_again():
    """A disturbance callable may return a view; the kernel gets the one layout it is
    compiled for (a new signature would compile for a minute and a half mid-run)."""
    from isstrack_pin.kernels import continuous as kernel_module

    model = load_robot("ur5")
    n = model.nv
    ctrl = ISSTrackingController(model, SinusoidTrajectory(model.neutral(), 0.2, 0.3), kappa=5.0)
    simulate(ctrl, q0=model.neutral(), p0=np.zeros(n), t_span=(0.0, 0.05))  # (compiled)
    before = set(kernel_module.closed_loop_to.signatures)
    wide = np.linspace(-1.0, 1.0, 2 * n)
    res = simulate(
        ctrl, q0=model.neutral(), p0=np.zeros(n), t_span=(0.0, 0.2),
        disturbance=lambda t: wide[::2],  # a view with a stride of two
    )  # fmt: skip
    assert set(kernel_module.closed_loop_to.signatures) == before
    assert res.meta["n_rhs"] > 0 and np.all(np.isfinite(res.q))
