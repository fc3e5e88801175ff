"""The hybrid integration behind simulate: every solver in every mode, Ctrl-C, a start outside
the flow set, the slow-stiffness warning, and no model evaluation done twice."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest
from conftest import cached_model

from isstrack_pin import IsstrackError, IsstrackWarning
from isstrack_pin import kernels as _kernels
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.exceptions import SimulationInterrupted, SlowSimulationWarning
from isstrack_pin.simulation.continuous import SLOW_STEPS, observer_stiffness, simulate
from isstrack_pin.trajectories import PaperTrajectory

Q0, P0 = [0.0, 0.0], [-1.0, 2.0]
GAINS = {"alpha": 0.1, "K_p": 6.0, "K_d": 10.0}


def _ctrl(kappa=1.0, model="urdf_arm"):
    return ISSTrackingController(cached_model(model), PaperTrajectory(), kappa=kappa, **GAINS)


@pytest.mark.parametrize("method", ["LSODA", "BDF", "Radau"])
def test_implicit_and_multistep_methods_work_in_every_mode_at_the_same_cost(method, capsys):
    """Streaming and the progress bar no longer restart the solver: the same steps, the same
    number of right-hand-side evaluations and the same samples as a quiet run."""
    arm = "two_link_vertical"  # relative angles: one jump at t ≈ 0.008 s
    quiet = simulate(_ctrl(model=arm), q0=Q0, p0=P0, t_span=(0.0, 6.0), method=method)
    seen = []
    loud = simulate(
        _ctrl(model=arm),
        q0=Q0,
        p0=P0,
        t_span=(0.0, 6.0),
        method=method,
        progress=True,
        callback=lambda t, q, jumped: seen.append(t),
    )
    assert loud.meta["n_rhs"] == quiet.meta["n_rhs"]
    assert loud.meta["n_steps"] == quiet.meta["n_steps"]
    np.testing.assert_array_equal(loud.W, quiet.W)
    np.testing.assert_array_equal(loud.jump_times, quiet.jump_times)
    assert seen == list(loud.t)
    assert quiet.n_jumps > 0 and np.all(np.isfinite(quiet.W))
    # the stiff solvers agree with RK45 on the run itself
    rk = simulate(_ctrl(model=arm), q0=Q0, p0=P0, t_span=(0.0, 6.0), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(quiet.q, rk.q, atol=1e-3)


def test_ctrl_c_keeps_the_samples_computed_so_far():
    calls = []

    def interrupt(t, q, jumped):
        calls.append(t)
        if len(calls) == 40:
            raise KeyboardInterrupt

    with pytest.raises(SimulationInterrupted, match=r"interrupted at t = 0\.39") as info:
        simulate(_ctrl(), q0=Q0, p0=P0, t_span=(0.0, 5.0), callback=interrupt)
    partial = info.value.partial
    assert isinstance(info.value, IsstrackError)
    assert partial.meta["partial"] is True
    np.testing.assert_array_equal(partial.t, calls)
    full = simulate(_ctrl(), q0=Q0, p0=P0, t_span=(0.0, 5.0))
    k = len(calls)
    np.testing.assert_array_equal(partial.q, full.q[:k])
    np.testing.assert_array_equal(partial.W, full.W[:k])


def test_an_initial_state_outside_the_flow_set_jumps_before_integrating():
    """φ(0) = 0 is outside C: the jump rule (19) brings φ to the smallest multiple of κ inside
    C (3κ for the paper's state, section 5.1) at t0, and the run is then the paper's."""
    kappa = 2.0
    start_out = simulate(
        _ctrl(kappa), q0=Q0, p0=P0, t_span=(0.0, 3.0), controller_init={"phi0": 0.0}
    )
    paper = simulate(_ctrl(kappa), q0=Q0, p0=P0, t_span=(0.0, 3.0))
    assert start_out.phi[0] == pytest.approx(3 * kappa)
    assert list(start_out.jump_times[:3]) == [0.0, 0.0, 0.0]
    np.testing.assert_array_equal(start_out.jump_times[3:], paper.jump_times)
    np.testing.assert_allclose(start_out.W, paper.W, rtol=1e-12)
    # the observer corrects itself: the estimation error decays as in the paper's run
    assert start_out.H_o[-1] < 1e-3 * start_out.H_o[0]


def test_slow_stiffness_warns_and_names_a_fast_kappa():
    with warnings.catch_warnings():
        warnings.simplefilter("error", SlowSimulationWarning)
        with pytest.raises(SlowSimulationWarning, match=r"κ ≤ ([0-9.e+]+) would be fast") as w:
            simulate(_ctrl(kappa=1e5), q0=Q0, p0=P0, t_span=(0.0, 1.0))
    assert issubclass(SlowSimulationWarning, IsstrackWarning)
    fast = float(str(w.value).split("κ ≤ ")[1].split(" ")[0])
    ctrl = _ctrl(kappa=fast)
    ctrl.reset(0.0, np.zeros(2))
    # the advised κ keeps the predicted RK45 step count at the threshold (3.3: RK45's bound)
    assert observer_stiffness(ctrl, np.zeros(2)) * 1.0 / 3.3 <= SLOW_STEPS * (1 + 1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SlowSimulationWarning)
        simulate(_ctrl(kappa=fast / 10), q0=Q0, p0=P0, t_span=(0.0, 0.2))
        simulate(_ctrl(kappa=1e5), q0=Q0, p0=P0, t_span=(0.0, 1e-3), method="LSODA")


@pytest.mark.parametrize("one_call", [False, True], ids=["general", "one_call_flow"])
def test_one_crba_per_configuration_and_none_repeated(monkeypatch, one_call):
    """The geometry is computed once per (t, state): the right-hand side, the event function,
    the plant and the recording share it, so no configuration sees a second mass matrix
    (CRBA's, the one-call geometry's from the kinematic tree, or the one-call flow's). The
    general path is the one a controller whose ``evaluate`` is replaced takes; the one-call
    flow's check at set-up forms q0's M a second time, and that is the one repeat allowed."""
    crba_q: list[bytes] = []
    rhs_q: list[bytes] = []
    real_crba, real_tree = pin.crba, _kernels.tree_geometry_kernel
    real_flow = _kernels.closed_loop_kernel

    def counting_crba(model, data, q):
        crba_q.append(np.asarray(q).tobytes())
        return real_crba(model, data, q)

    def counting_tree(q, *args):
        crba_q.append(np.asarray(q).tobytes())
        return real_tree(q, *args)

    def counting_flow(q, *args):
        crba_q.append(np.asarray(q).tobytes())
        rhs_q.append(np.asarray(q).tobytes())
        return real_flow(q, *args)

    model = cached_model("two_link_vertical")
    ctrl = ISSTrackingController(model, PaperTrajectory(), kappa=1.0, **GAINS)
    real_evaluate = ctrl.evaluate

    def counting_evaluate(t, q, x):
        rhs_q.append(q.tobytes())
        return real_evaluate(t, q, x)

    if not one_call:  # (an instance's own evaluate: the general right-hand side)
        monkeypatch.setattr(ctrl, "evaluate", counting_evaluate)
    monkeypatch.setattr(pin, "crba", counting_crba)
    monkeypatch.setattr(_kernels, "tree_geometry_kernel", counting_tree)
    monkeypatch.setattr(_kernels, "closed_loop_kernel", counting_flow)
    res = simulate(ctrl, q0=Q0, p0=P0, t_span=(0.0, 4.0))
    monkeypatch.setattr(pin, "crba", real_crba)
    monkeypatch.setattr(_kernels, "tree_geometry_kernel", real_tree)
    q0 = np.asarray(Q0, dtype=np.float64).tobytes()
    if one_call:  # reset's M at q0, the set-up check's; the first right-hand side reuses it
        assert crba_q.count(q0) == 2
        crba_q.remove(q0)
    assert res.n_jumps > 0 and res.meta["n_rhs"] >= len(rhs_q)
    if not one_call:  # (restarts after jumps at a known q take the general right-hand side)
        assert res.meta["n_rhs"] == len(rhs_q)
    else:
        assert res.meta["n_rhs"] - len(rhs_q) <= res.n_jumps
    assert len(crba_q) == len(set(crba_q)), "a configuration got a second CRBA"
    assert set(rhs_q) <= set(crba_q)
    # what else needed a CRBA: event localisation and interpolated output samples only
    assert len(crba_q) - len(set(rhs_q)) <= res.t.size + 60 * res.n_jumps


def test_progress_follows_wall_time_step_by_step(monkeypatch):
    """The bar is fed after every solver step (at most every 0.1 s of wall time), not per
    chunk of simulated time: a stiff run shows progress from its first steps on."""
    import isstrack_pin.simulation.hybrid_integration as hi

    updates: list[float] = []

    class FakeBar:
        def __init__(self, total, delay, **kwargs):
            assert delay == 1.0  # appears after one second of wall time
            self.total, self.n = total, 0.0

        def update(self, dt):
            self.n += dt
            updates.append(self.n)

        def close(self):
            pass

    clock = [0.0]

    def fake_clock():
        clock[0] += 0.2  # every step "takes" 0.2 s of wall time
        return clock[0]

    import tqdm

    monkeypatch.setattr(tqdm, "tqdm", FakeBar)
    monkeypatch.setattr(hi.time, "perf_counter", fake_clock)
    res = simulate(_ctrl(kappa=50.0), q0=Q0, p0=P0, t_span=(0.0, 0.5), progress=True)
    assert len(updates) >= res.meta["n_steps"] - 1 > 50  # more than one per 1/50 chunk
    assert updates[-1] == pytest.approx(0.5)
    assert np.all(np.diff(updates) > 0)
