"""The control law (29), (32), (33), (39) with the flow (20), the geometry (8), (14)–(18) and the
flow margin (20) against the paper's formulas written out term by term (tests/paper_formulas.py),
to 1e-12, on every example robot: the plain forms called directly, and the controller's
evaluation with each backend (the compiled twins, the plain forms)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_chain
from paper_formulas import paper_flow_margin, paper_geometry, paper_law

from isstrack_pin import kernels as _kernels
from isstrack_pin import load_robot, momentum_geometry
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.control.law import tracking_law
from isstrack_pin.geometry.momentum import geometry_from_terms, momentum_factors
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
    """Both backends: the compiled twins (the ``fast`` extra) and the plain forms."""
    if request.param == "numpy":
        monkeypatch.setattr(_kernels, "AVAILABLE", False)
    else:
        assert _kernels.AVAILABLE, "the test extra installs numba: the kernels must be tested"
    return request.param


@pytest.mark.parametrize("name", MODELS)
def test_plain_forms_match_the_paper(name, get_model, sample_q, monkeypatch):
    """tracking_law, momentum_factors and the observer's flow_margin_plain, called directly."""
    monkeypatch.setattr(_kernels, "AVAILABLE", False)
    model = _model(name, get_model)
    n = model.nv
    rng = np.random.default_rng(12)
    traj = SinusoidTrajectory(model.neutral(), 0.3, 0.4, phase=np.linspace(0, 1, n))
    ctrl = ISSTrackingController(
        model, traj, alpha=0.3, K_p=np.diag(np.linspace(1, 9, n)), K_d=4.0, kappa=2.5
    )
    law = ctrl.law
    for q in sample_q(model, name, k=3, salt=6):
        ref = paper_geometry(model, q)
        terms = model.terms(q)
        lam, _, _, T, T_inv, dT_inv = momentum_factors(terms.M, terms.dM)
        _close(T, ref.T, "T")
        _close(T_inv, ref.T_inv, "T_inv")
        _close(dT_inv, ref.dT_inv, "dT_inv")
        _close(lam, np.linalg.eigvalsh(ref.M), "eigenvalues")
        g = geometry_from_terms(terms)
        x_p, phi, t = rng.uniform(-1, 1, n), float(rng.uniform(0, 30)), float(rng.uniform(0, 5))
        p_hat = x_p + phi * q
        margin = ctrl.observer.flow_margin_plain(g, p_hat, phi)
        expected = paper_flow_margin(ref, p_hat, phi, 2.5)
        assert margin == pytest.approx(expected, rel=0, abs=TOL * max(1.0, abs(expected)))
        sample = traj.evaluate(t)
        out = tracking_law(
            g, q, x_p, phi, sample, ctrl.gains, undamped=law.undamped, unit_input=law.unit_input
        )
        want = paper_law(ref, sample, x_p, phi, 0.3, ctrl.gains.K_p, ctrl.gains.K_d)
        for field, value in want.items():
            _close(getattr(out, field), value, field)
        # the model flags are shortcuts only: the general form gives the same law
        general = tracking_law(g, q, x_p, phi, sample, ctrl.gains)
        for field, value in want.items():
            _close(getattr(general, field), value, f"{field} (no shortcuts)")


@pytest.mark.parametrize("name", MODELS)
def test_controller_matches_the_paper_on_both_backends(name, get_model, sample_q, fast_path):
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
        g, ref = momentum_geometry(model, q), paper_geometry(model, q)
        _close(g.T, ref.T, "T")
        _close(g.T_inv, ref.T_inv, "T_inv")
        _close(g.dT_inv, ref.dT_inv, "dT_inv")
        p = rng.uniform(-1, 1, n)
        _close(g.S(p), ref.S(p), "S")
        _close(g.S_bar(p), ref.S_bar(p), "S_bar")
        margin = ctrl.flow_margin(t, q, x_p)
        expected = paper_flow_margin(ref, x_p + ctrl.phi * q, ctrl.phi, 3.0)
        assert margin == pytest.approx(expected, rel=0, abs=TOL * max(1.0, abs(expected)))
        out = ctrl.output(t, q, x_p)
        want = paper_law(ref, traj.evaluate(t), x_p, ctrl.phi, 0.2, ctrl.gains.K_p, ctrl.gains.K_d)
        if fast_path == "compiled":  # the twin's output leaves ∇_{p_e}H̃_e and q̇̂ to the caller
            assert out.grad_p is None and out.qdot_hat is None
            del want["grad_p"], want["qdot_hat"]
        for field, value in want.items():
            _close(getattr(out, field), value, field)
        u, xp_dot = ctrl.evaluate(t, q, x_p)
        _close(u, want["u"], "evaluate u")
        _close(xp_dot, want["xp_dot"], "evaluate xp_dot")


def test_step_output_reuses_the_reference_part_only_at_the_same_instant(get_model, monkeypatch):
    """TrackingLaw.step_output (the sampled step's): the law of output() but H̃_e, whatever
    the previous call was; the reference part is reused only for the same t, q and geometry."""
    monkeypatch.setattr(_kernels, "AVAILABLE", False)
    model = get_model("panda")
    n = model.nv
    traj = SinusoidTrajectory(model.neutral(), 0.3, 0.4, phase=np.linspace(0, 1, n))
    ctrl = ISSTrackingController(model, traj, kappa=2.0)
    law, rng = ctrl.law, np.random.default_rng(5)
    q1, q2 = (model.neutral() + rng.uniform(-0.4, 0.4, n) for _ in range(2))
    g1, g2 = momentum_geometry(model, q1), momentum_geometry(model, q2)
    x1, x2, phi = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), 7.0
    law.step_output(0.3, q1, x1, phi, g1)
    # same instant; then a new t, a new geometry and q, a new q object: each must be recomputed
    for t, q, x, g in ((0.3, q1, x2, g1), (0.5, q1, x2, g1), (0.5, q2, x1, g2),
                       (0.5, q2.copy(), x2, g2), (0.5, q1, x2, g2)):  # fmt: skip
        got = law.step_output(t, q, x, phi, g, same_instant=True)
        want = law.output(t, q, x, phi, g)
        assert np.isnan(got.H_e) and np.isfinite(want.H_e)
        for field in ("u", "u_o", "xp_dot", "p_hat", "p_d", "q_d", "q_e", "p_e", "y_e",
                      "grad_p", "qdot_hat"):  # fmt: skip
            _close(getattr(got, field), getattr(want, field), f"{field} at t = {t}")
