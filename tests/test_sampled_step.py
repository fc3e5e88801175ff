"""The compiled sampled step (isstrack_pin.kernels.sampled_step, the twin of
isstrack_pin.control.sampled_step) against its plain path, sample for sample, to 1e-12 (issue
11: the fast path matches the numpy path; a short run of it is a row of tests/test_twins.py)."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest
from conftest import count_calls, random_chain

from isstrack_pin import kernels as _kernels
from isstrack_pin import load_robot, momentum_geometry, reparametrize
from isstrack_pin.control import sampled_step as sampled_step_module
from isstrack_pin.control.compiled_sample import compiled_sample
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.models import PAPER_P
from isstrack_pin.plants import ModelPlant
from isstrack_pin.trajectories import PaperTrajectory, SinusoidTrajectory

TOL = 1e-12
#: "chain20": a random 20-DOF chain, above the kernels' small-matrix size (BLAS products)
MODELS = ("panda", "ur5", "two_link_vertical", "paper_arm", "urdf_arm", "damped_input", "chain20")


def _model(name, get_model):
    if name == "chain20":
        return random_chain(7, 20)
    if name == "damped_input":  # constant D0 ≠ 0 and G0 ≠ I
        rng = np.random.default_rng(3)
        G0 = np.eye(6) + 0.2 * rng.standard_normal((6, 6))
        return load_robot("ur5", damping=np.linspace(0.5, 2.0, 6), input_matrix=G0)
    return get_model(name)


def _measurements(model, n_samples, h, step):
    """A measured q with a step of ``step`` rad at a third (p̂ grows and the observer jumps
    during the run, not only at the first sample) and a sample period that changes once."""
    n = model.nv
    c = model.neutral()
    phase = np.linspace(0.0, np.pi, n)
    shape = np.cos(2.0 * np.arange(n))  # not uniform: the paper arm's M depends on θ₁ − θ₂
    times = np.cumsum(np.r_[0.0, np.where(np.arange(n_samples - 1) < n_samples // 2, h, 2 * h)])
    qs = [
        c + 0.2 * np.sin(phase + 3.0 * t) + step * (k >= n_samples // 3) * shape
        for k, t in enumerate(times)
    ]
    return times, qs


def _run(
    model, times, qs, mode, delay, compiled, monkeypatch, torque_limits=None, scheme="heun",
    one_call=None,
):  # fmt: skip
    """The step's rows over (times, qs): the numpy path (``compiled`` False) or the compiled
    one; ``one_call`` True demands the whole sample in one kernel call (control/
    compiled_sample.py), False forbids it (the general compiled path), None lets the step
    choose."""
    monkeypatch.setattr(_kernels, "AVAILABLE", compiled)
    _kernels.usable()  # the compiled kernels in place of their stubs
    if one_call is False:
        monkeypatch.setattr(sampled_step_module, "compiled_sample", lambda step: None)
    name = "step_kernel" if scheme == "heun" else "exponential_step_kernel"
    if one_call:
        name = "sample_kernel"
    kernel = getattr(_kernels, name)  # (put back below, before the plain step runs)
    calls = count_calls(monkeypatch, _kernels, name)
    traj = SinusoidTrajectory(model.neutral(), 0.15, 0.3, phase=np.linspace(0, 1, model.nv))
    ctrl = ISSTrackingController(
        model,
        traj,
        kappa=2.0,
        geometry_prediction=mode,
        measurement_delay=delay,
        torque_limits=torque_limits,
        sampled_scheme=scheme,
    )
    ctrl.reset(times[0], qs[0], phi0=0.0)  # outside C: jumps at the first sample
    rows = []
    for t, q in zip(times, qs, strict=True):
        u = ctrl.step(t, q)
        last = ctrl.last
        rows.append(
            (u, ctrl.x_p.copy(), last.p_hat, last.qdot_hat, last.phi, last.jumps,
             last.flow_margin, last.stiffness)
        )  # fmt: skip
    assert bool(calls) == compiled  # the path under test ran
    monkeypatch.setattr(_kernels, name, kernel)
    monkeypatch.setattr(sampled_step_module, "compiled_sample", compiled_sample)
    return rows


@pytest.mark.filterwarnings("ignore::isstrack_pin.exceptions.SampledLoopStiffnessWarning")
@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize(("mode", "delay"), [("expand", 0), ("expand", 1), ("sample", 0)])
def test_compiled_step_matches_the_numpy_step(name, mode, delay, get_model, monkeypatch):
    assert _kernels.AVAILABLE and _kernels.usable(), "the test extra installs numba"
    model = _model(name, get_model)
    for step in (0.3, -0.3, 1.0, -1.0, 2.0, -2.0, 3.0, -3.0):  # a step of q that makes φ jump
        times, qs = _measurements(model, 120, 2e-3, step)
        ref = _run(model, times, qs, mode, delay, False, monkeypatch)
        if sum(r[5] for r in ref[1:]) > 0:
            break
    assert ref[0][5] > 0 and sum(r[5] for r in ref[1:]) > 0, "jumps at and after the start"
    fast = _run(model, times, qs, mode, delay, True, monkeypatch)
    what = ("u", "x_p", "p_hat", "qdot_hat", "phi", "jumps", "flow_margin", "stiffness")
    for k, (a, b) in enumerate(zip(fast, ref, strict=True)):
        for key, x, y in zip(what, a, b, strict=True):
            scale = max(1.0, float(np.max(np.abs(y))))
            np.testing.assert_allclose(x, y, rtol=0, atol=TOL * scale, err_msg=f"{key} at {k}")


def test_reset_loads_the_step_kernels_and_leaves_the_state_alone(get_model):
    """numba loads a kernel on its first call (tens of ms): reset() makes those calls on a
    scratch copy, so a real-time loop's first sample does not pay them (checked in a fresh
    process, where nothing else has called them); simulate() does not (warm_up=False)."""
    script = (
        "import numpy as np\n"
        "from isstrack_pin import load_robot\nfrom isstrack_pin.kernels import sampled_step as k\n"
        "from isstrack_pin.simulation.continuous import simulate\n"
        "from isstrack_pin.control.iss_controller import ISSTrackingController\n"
        "m = load_robot('panda')\n"
        "c = ISSTrackingController(m, lambda t: m.neutral(), kappa=2.0)\n"
        "simulate(c, q0=m.neutral(), p0=np.zeros(m.nv), t_span=(0.0, 0.01))\n"
        "s, t = k.exponential_step_kernel, k.exponential_torque_kernel\n"
        "one = k.sample_kernel\n"
        "loaded = lambda: len(s.signatures) + len(t.signatures) + len(one.signatures)\n"
        "after_simulate = loaded()\n"
        "c.reset(0.0, m.neutral())\n"
        "print(after_simulate, len(one.signatures), len(s.signatures) + len(t.signatures))\n"
        "c2 = ISSTrackingController(m, lambda t: m.neutral(), kappa=2.0, measurement_delay=1)\n"
        "c2.reset(0.0, m.neutral())\n"
        "print(len(s.signatures), len(t.signatures))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=300
    ).stdout.split()
    # a continuous-time simulation does not load them (it never calls step()); reset() does:
    # on Panda the one-call kernel only; with a delay, the general path's two
    assert out == ["0", "1", "0", "1", "1"], out
    # the state reset() returns is the numpy path's (which has nothing to load)
    model = get_model("panda")
    traj = SinusoidTrajectory(model.neutral(), 0.15, 0.3)
    q0, p0 = model.neutral() + 0.05, np.full(model.nv, 0.1)
    ctrl = ISSTrackingController(model, traj, kappa=2.0)
    x0 = ctrl.reset(0.0, q0, p_hat0=p0)
    assert ctrl.last is None and ctrl.sampled.memory.t == 0.0
    assert ctrl.sampled.memory.xp_free is None
    ctrl_np = ISSTrackingController(model, traj, kappa=2.0)
    _kernels.AVAILABLE = False
    try:
        x_np = ctrl_np.reset(0.0, q0, p_hat0=p0)
    finally:
        _kernels.AVAILABLE = True
    np.testing.assert_allclose(x0, x_np, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ctrl.x_p, x_np, rtol=0, atol=1e-14)
    assert ctrl.phi == ctrl_np.phi


def test_warm_up_passes_on_the_first_uses_compiling_announcement_only(get_model, monkeypatch):
    """reset's warm-up runs the step on a scratch state with its warnings silenced (a scratch
    run's loop warnings are not the user's), but numba's compiling on a first use is: its
    announcement is shown once, at the line it names (the caller's)."""
    from isstrack_pin.exceptions import CompilingKernelsWarning, SampledLoopStiffnessWarning

    model = get_model("panda")
    ctrl = ISSTrackingController(model, SinusoidTrajectory(model.neutral(), 0.15, 0.3), kappa=2.0)
    real_call = sampled_step_module.SampledDataStep.__call__

    def announcing(self, t, q):
        warnings.warn_explicit("compiling", CompilingKernelsWarning, "user.py", 7)
        warnings.warn("a scratch loop's", SampledLoopStiffnessWarning, stacklevel=1)
        return real_call(self, t, q)

    monkeypatch.setattr(sampled_step_module.SampledDataStep, "__call__", announcing)
    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("always")
        ctrl.reset(0.0, model.neutral())
    assert [(w.category, w.filename, w.lineno) for w in shown] == [
        (CompilingKernelsWarning, "user.py", 7)
    ] * 2  # (the warm-up's two samples; numba announces its first compilation only)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CompilingKernelsWarning)  # the user's filters apply
        with pytest.raises(CompilingKernelsWarning):
            ctrl.reset(0.0, model.neutral())


@pytest.mark.filterwarnings("ignore::isstrack_pin.exceptions.SampledLoopStiffnessWarning")
@pytest.mark.parametrize("name", ["urdf_arm", "damped_input", "panda"])
@pytest.mark.parametrize("delay", [0, 1])
def test_compiled_step_matches_the_numpy_step_under_saturation(name, delay, get_model, monkeypatch):
    """One joint limited near the median of its demand: the held torque is clipped at about
    half the samples, so both paths suspend u_o (39) over some periods and not over others.
    The limit lies in the widest gap between demands near the median, not on one of them (a
    demand equal to the limit to rounding is clipped by one path and not the other)."""
    model = _model(name, get_model)
    times, qs = _measurements(model, 120, 2e-3, 1.0)
    free = _run(model, times, qs, "expand", delay, False, monkeypatch)
    demand = np.abs([r[0] for r in free[1:]])
    j = int(np.argmax(demand.max(axis=0)))
    limits = 10.0 * demand.max(axis=0)
    d = np.sort(demand[:, j])
    i = len(d) // 3 + int(np.argmax(np.diff(d[len(d) // 3 : 2 * len(d) // 3])))
    limits[j] = 0.5 * (d[i] + d[i + 1])
    ref = _run(model, times, qs, "expand", delay, False, monkeypatch, limits)
    fast = _run(model, times, qs, "expand", delay, True, monkeypatch, limits)
    clipped = [bool(np.any(np.abs(r[0]) == limits)) for r in ref]
    assert 10 < sum(clipped) < len(clipped) - 10, "clipped at some samples, not at others"
    what = ("u", "x_p", "p_hat", "qdot_hat", "phi", "jumps", "flow_margin", "stiffness")
    for k, (a, b) in enumerate(zip(fast, ref, strict=True)):
        for key, x, y in zip(what, a, b, strict=True):
            scale = max(1.0, float(np.max(np.abs(y))))
            np.testing.assert_allclose(x, y, rtol=0, atol=TOL * scale, err_msg=f"{key} at {k}")


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("limits", [(20.0, 5.0), (100.0, 100.0)])
def test_one_heun_step_by_hand_with_the_clipped_torque(compiled, limits, monkeypatch):
    """(19)–(20) by Heun's rule written out with the observer's own flow
    (HybridMomentumObserver.derivative): the held torque is the demand clipped to the limits
    (here [62.3, −13.5] N·m: one joint above +20, one below −5), and over a period whose
    torque was clipped u_o = 0; without clipping the flow has G(u + u_o), u_o of (39)."""
    monkeypatch.setattr(_kernels, "AVAILABLE", compiled)
    arm = reparametrize(load_robot("two_link_vertical", gravity=9.8), PAPER_P)
    limits = np.array(limits)
    ctrl = ISSTrackingController(
        arm, PaperTrajectory(), kappa=1.0, torque_limits=limits, geometry_prediction="sample",
        sampled_scheme="heun",
    )  # fmt: skip
    q0, q1, h = np.array([-0.4, 2.0]), np.array([-0.4006, 2.0004]), 2e-3
    ctrl.reset(0.0, q0, p_hat0=np.array([1.0, -2.0]))
    u0 = ctrl.step(0.0, q0)  # the first sample: the torque of the law at the sample itself
    x0, phi = ctrl.x_p.copy(), ctrl.phi
    law0 = ctrl.output(0.0, q0, x0)
    demand = law0.u
    clipped = bool(np.any(np.abs(demand) > limits))
    if clipped:
        assert demand[0] > limits[0] and demand[1] < -limits[1]  # both sides of the limits
    np.testing.assert_allclose(u0, np.clip(demand, -limits, limits), rtol=0, atol=1e-12)
    assert ctrl.last.saturated == clipped and np.array_equal(ctrl.last.u, u0)

    obs, g0, g1 = ctrl.observer, momentum_geometry(arm, q0), momentum_geometry(arm, q1)

    def flow(g, x, law):  # ẋ_p of (20) with the held u0, and u_o only if u0 was not clipped
        u_o = np.zeros(2) if clipped else law.u_o
        return obs.derivative(g, x + phi * g.q, phi, g.G @ (u0 + u_o))

    f1 = flow(g0, x0, law0)
    x_pred = x0 + h * f1
    f2 = flow(g1, x_pred, ctrl.output(h, q1, x_pred))
    x1 = x0 + 0.5 * h * (f1 + f2)
    ctrl.step(h, q1)
    assert ctrl.last.jumps == 0
    np.testing.assert_allclose(ctrl.x_p, x1, rtol=0, atol=1e-12 * max(1.0, np.abs(x1).max()))


def test_the_estimate_survives_torque_saturation():
    """Issue 17: torque_limits=[5, 2] on the 2-link arm of section 5 (gravity alone needs about
    44 N·m at rest, so the held torque is clipped at 99 % of the samples). With u_o (39) kept,
    ‖p̂ − p‖ reached 31 within 1 s (‖p‖ ≤ 9). With u_o suspended while clipped, the observer
    is the one of Proposition 1(c): as long as every torque so far was clipped,
    ‖p̃(t)‖ ≤ ‖p̃(0)‖ e^{−κt/2}, the bound (23) with δ = 0, and afterwards it never exceeds
    ‖p̃(0)‖; the velocity estimate T p̂ stays usable."""
    arm = reparametrize(load_robot("two_link_vertical", gravity=9.8), PAPER_P)
    kappa, rate = 1.0, 1000.0
    ctrl = ISSTrackingController(arm, PaperTrajectory(), kappa=kappa, torque_limits=[5.0, 2.0])
    plant = ModelPlant(arm)  # Pinocchio's ABA with RK4, not the controller's formulas
    plant.reset(np.zeros(2), np.linalg.solve(arm.mass_matrix(np.zeros(2)), np.array([-1.0, 2.0])))
    ctrl.reset(0.0, plant.q, p_hat0=np.zeros(2))
    rows = []
    for k in range(2001):
        t = k / rate
        u = ctrl.step(t, plant.q)
        p = momentum_geometry(arm, plant.q).T_inv @ plant.v  # p = T⁻¹q̇ (10)
        rows.append((t, ctrl.last.saturated, np.linalg.norm(ctrl.last.p_hat - p),
                     np.linalg.norm(ctrl.last.qdot_hat - plant.v)))  # fmt: skip
        plant.step(u, 1.0 / rate)
    t, sat, err, v_err = (np.array(c, dtype=float) for c in zip(*rows, strict=True))
    first_free = t[sat == 0][0]
    assert 0.99 * len(t) > sat.sum() > 0.9 * len(t) and first_free > 1.0
    always = t < first_free  # every torque so far was clipped: u_o = 0 throughout
    assert np.all(err[always] <= err[0] * np.exp(-0.5 * kappa * t[always]) + 1e-12)
    assert err.max() <= err[0] and err[0] > 3.0  # p̃(0) = −p(0), ‖p(0)‖ = 3.6
    assert err[t >= 1.0].max() < 0.35 and v_err[t >= 1.0].max() < 0.2


@pytest.mark.parametrize("compiled", [False, True])
def test_several_jumps_at_a_sample_leave_p_hat_unchanged(compiled, get_model, monkeypatch):
    """(19) at a sample: k jumps subtract kκq from x_p (p̂ = x_p + φq unchanged), so after
    the first sample of a Panda started at φ = 0 (several jumps) x_p + φq is p̂(0)."""
    monkeypatch.setattr(_kernels, "AVAILABLE", compiled)
    model = get_model("panda")
    ctrl = ISSTrackingController(model, SinusoidTrajectory(model.neutral(), 0.1, 0.2), kappa=2.0)
    q = model.neutral() + 0.2
    p_hat = np.linspace(-1.0, 1.5, model.nv)
    ctrl.reset(0.0, q, p_hat0=p_hat, phi0=0.0)
    ctrl.step(0.0, q)
    assert ctrl.last.jumps >= 2 and ctrl.phi == 2.0 * ctrl.last.jumps
    np.testing.assert_allclose(ctrl.x_p + ctrl.phi * q, p_hat, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ctrl.last.p_hat, p_hat, rtol=0, atol=1e-12)
    assert ctrl.last.flow_margin > 0.0  # strictly inside C


@pytest.mark.parametrize("compiled", [False, True])
def test_a_state_on_the_flow_sets_boundary_does_not_jump(compiled, monkeypatch):
    """C (20) is closed: at margin exactly 0 (1-DOF unit mass, p̂ = 0, φ = κ) the step flows."""
    from test_observer import UNIT_MASS

    monkeypatch.setattr(_kernels, "AVAILABLE", compiled)
    model = load_robot(UNIT_MASS)
    ctrl = ISSTrackingController(model, SinusoidTrajectory([0.3], 0.0, 1.0), kappa=0.75)
    ctrl.reset(0.0, np.array([0.3]), phi0=0.75)
    ctrl.step(0.0, np.array([0.3]))
    assert ctrl.last.flow_margin == 0.0 and ctrl.last.jumps == 0 and ctrl.phi == 0.75


@pytest.mark.parametrize(
    ("compiled", "one_call"), [(True, True), (True, False), (False, None)],
    ids=["one-call", "general", "numpy"],
)  # fmt: skip
def test_a_loop_that_reuses_one_q_buffer_gets_the_same_samples(compiled, one_call, monkeypatch):
    """A driver that writes each measurement into the same array (``q_buf[:] = read()``):
    the step keeps its own copy of the last q, so the prediction gap (and with it the health
    monitor) sees the motion, not the buffer it was overwritten into (the gap was 1 then)."""
    monkeypatch.setattr(_kernels, "AVAILABLE", compiled)
    _kernels.usable()
    if one_call is False:
        monkeypatch.setattr(sampled_step_module, "compiled_sample", lambda step: None)
    model = load_robot("panda")
    times, qs = _measurements(model, 40, 1e-3, 0.0)
    traj = SinusoidTrajectory(model.neutral(), 0.15, 0.3)
    rows = []
    for reuse in (False, True):
        ctrl = ISSTrackingController(model, traj, kappa=2.0)
        ctrl.reset(0.0, qs[0])
        buf, out = np.empty(model.nv), []
        for t, q in zip(times[1:], qs[1:], strict=True):
            if reuse:
                buf[:] = q
            u = ctrl.step(t, buf if reuse else q.copy())
            out.append((u.copy(), ctrl.last.prediction_gap))
        rows.append(out)
        taken = ctrl.sampled._one_call is not None
        assert taken == bool(one_call), "the path under test ran"
    for (u_fresh, gap_fresh), (u_reused, gap_reused) in zip(*rows, strict=True):
        assert gap_reused == gap_fresh
        np.testing.assert_array_equal(u_reused, u_fresh)
    assert rows[0][-1][1] < 0.5  # (the estimate has converged: the gap is not the aliased 1)
