"""The compiled sampled step (isstrack_pin.sampled_step with the numba kernels) against its
numpy path, sample for sample, to 1e-12 (issue 11: the fast path matches the numpy path)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import random_chain

from isstrack_pin import _kernels, load_robot
from isstrack_pin.controller import ISSTrackingController
from isstrack_pin.trajectories import SinusoidTrajectory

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


def _run(model, times, qs, mode, delay, compiled, monkeypatch):
    monkeypatch.setattr(_kernels, "AVAILABLE", compiled)
    traj = SinusoidTrajectory(model.neutral(), 0.15, 0.3, phase=np.linspace(0, 1, model.nv))
    ctrl = ISSTrackingController(
        model, traj, kappa=2.0, geometry_prediction=mode, measurement_delay=delay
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
        assert (ctrl._cache_geom.X is not None) == compiled  # the path under test ran
    return rows


@pytest.mark.filterwarnings("ignore::isstrack_pin.sampled_control.SampledLoopStiffnessWarning")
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
        "from isstrack_pin import load_robot, _sampled_kernels_numba as k\n"
        "from isstrack_pin.simulation import simulate\n"
        "from isstrack_pin.controller import ISSTrackingController\n"
        "m = load_robot('panda')\n"
        "c = ISSTrackingController(m, lambda t: m.neutral(), kappa=2.0)\n"
        "simulate(c, q0=m.neutral(), p0=np.zeros(m.nv), t_span=(0.0, 0.01))\n"
        "loaded = lambda: len(k.step_kernel.signatures) + len(k.torque_kernel.signatures)\n"
        "after_simulate = loaded()\n"
        "c.reset(0.0, m.neutral())\n"
        "print(after_simulate, len(k.step_kernel.signatures), len(k.torque_kernel.signatures))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=300
    ).stdout.split()
    # a continuous-time simulation does not load them (it never calls step()); reset() does
    assert out == ["0", "1", "1"], out
    # the state reset() returns is the numpy path's (which has nothing to load)
    model = get_model("panda")
    traj = SinusoidTrajectory(model.neutral(), 0.15, 0.3)
    q0, p0 = model.neutral() + 0.05, np.full(model.nv, 0.1)
    ctrl = ISSTrackingController(model, traj, kappa=2.0)
    x0 = ctrl.reset(0.0, q0, p_hat0=p0)
    assert ctrl.last is None and ctrl._loop.t == 0.0 and ctrl._loop.xp_free is None
    ctrl_np = ISSTrackingController(model, traj, kappa=2.0)
    _kernels.AVAILABLE = False
    try:
        x_np = ctrl_np.reset(0.0, q0, p_hat0=p0)
    finally:
        _kernels.AVAILABLE = True
    np.testing.assert_allclose(x0, x_np, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ctrl.x_p, x_np, rtol=0, atol=1e-14)
    assert ctrl.phi == ctrl_np.phi
