"""The fast path (geometry in M's eigenbasis, rearranged control law) against the plain numpy
reference written straight from the formulas, to 1e-12, on every example robot."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_chain

from isstrack_pin import kernels as _kernels
from isstrack_pin import load_robot, momentum_geometry
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.geometry.reference import (
    reference_control,
    reference_flow_margin,
    reference_geometry,
)
from isstrack_pin.models.robots import TESTED_ROBOTS
from isstrack_pin.trajectories import SinusoidTrajectory

#: "chain20": a random 20-DOF chain, above the kernels' small-matrix size (BLAS products)
MODELS = (*TESTED_ROBOTS, "two_link_vertical", "paper_arm", "urdf_arm", "damped_input", "chain20")
TOL = 1e-12


def _model(name, get_model):
    if name == "chain20":
        return random_chain(7, 20)
    if name == "damped_input":  # non-trivial constant D0 and G0 on a URDF robot
        n = 6
        rng = np.random.default_rng(3)
        G0 = np.eye(n) + 0.2 * rng.standard_normal((n, n))
        return load_robot("ur5", damping=np.linspace(0.5, 2.0, n), input_matrix=G0)
    return get_model(name)


def _close(a, b, what):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1.0, float(np.abs(b).max()))
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL * scale, err_msg=what)


@pytest.fixture(params=["compiled", "numpy"])
def fast_path(request, monkeypatch):
    """Both fast paths: the numba kernels (the ``fast`` extra) and the numpy one."""
    if request.param == "numpy":
        monkeypatch.setattr(_kernels, "AVAILABLE", False)
    else:
        assert _kernels.AVAILABLE, "the test extra installs numba: the kernels must be tested"
    return request.param


@pytest.mark.parametrize("name", MODELS)
def test_fast_path_matches_the_plain_reference(name, get_model, sample_q, fast_path):
    model = _model(name, get_model)
    n = model.nv
    rng = np.random.default_rng(11)
    traj = SinusoidTrajectory(model.neutral(), 0.3, 0.4, phase=np.linspace(0, 1, n))
    ctrl = ISSTrackingController(
        model, traj, alpha=0.2, K_p=np.diag(np.linspace(2, 8, n)), K_d=7.0, kappa=3.0
    )
    for q in sample_q(model, name, k=3, salt=5):
        x_p = rng.uniform(-1, 1, n)
        ctrl.phi = float(rng.uniform(0, 30))
        t = float(rng.uniform(0, 5))
        g, ref = momentum_geometry(model, q), reference_geometry(model, q)
        _close(g.T, ref.T, "T")
        _close(g.T_inv, ref.T_inv, "T_inv")
        _close(g.dT_inv, ref.dT_inv, "dT_inv")
        p = rng.uniform(-1, 1, n)
        _close(g.S(p), ref.S(p), "S")
        _close(g.S_bar(p), ref.S_bar(p), "S_bar")
        margin = ctrl.flow_margin(t, q, x_p)
        expected = reference_flow_margin(ref, x_p + ctrl.phi * q, ctrl.phi, 3.0)
        assert margin == pytest.approx(expected, rel=0, abs=TOL * max(1.0, abs(expected)))
        out = ctrl.output(t, q, x_p)
        want = reference_control(
            ref, traj.evaluate(t), x_p, ctrl.phi, 0.2, ctrl.gains.K_p, ctrl.gains.K_d
        )
        for field, value in want.items():
            _close(getattr(out, field), value, field)
        u, xp_dot = ctrl.evaluate(t, q, x_p)
        _close(u, want["u"], "evaluate u")
        _close(xp_dot, want["xp_dot"], "evaluate xp_dot")


def test_a_broken_numba_install_falls_back_to_numpy_with_a_warning(monkeypatch, get_model):
    from isstrack_pin import IsstrackWarning

    def broken():
        raise ImportError("numba is broken here")

    monkeypatch.setattr(_kernels, "AVAILABLE", True)
    monkeypatch.setattr(_kernels, "_LOADED", False)
    monkeypatch.setattr(_kernels, "_load", broken)
    model = get_model("panda")
    q = model.neutral()
    with pytest.warns(IsstrackWarning, match="numba is broken here"):
        g = momentum_geometry(model, q)
    assert not _kernels.AVAILABLE and g.X is None  # the numpy path
    _close(g.dT_inv, reference_geometry(model, q).dT_inv, "dT_inv")
