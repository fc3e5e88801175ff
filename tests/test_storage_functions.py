"""W, H_o and H̃_e against formulas (21), (33), (40) written here, and the ISS bound (42)
against constants computed here (not the library's own metadata)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import sqrtm

from isstrack_pin import load_robot, reparametrize
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.models import PAPER_P
from isstrack_pin.simulation.continuous import simulate
from isstrack_pin.simulation.sample_and_hold import simulate_sampled
from isstrack_pin.studies.paper import run_paper
from isstrack_pin.trajectories import PaperTrajectory

ALPHA = 0.3
K_P = np.array([[6.0, 1.5], [1.5, 4.0]])  # not a multiple of I: catches a factor on K_p


@pytest.fixture(scope="module")
def arm():
    return reparametrize(load_robot("two_link_vertical", gravity=9.8), PAPER_P)


def H_e_formula(model, t, q, p_hat):
    """(33): ½‖p_e‖² + ½‖q_e + αp_e‖²_{K_p}, p_e = p̂ − T⁻¹(q)q̇_d (27)–(28), T⁻¹ = M^{1/2}."""
    qd, qd_dot, _ = PaperTrajectory().evaluate(t)
    p_e = p_hat - np.real(sqrtm(model.mass_matrix(q))) @ qd_dot
    s = q - qd + ALPHA * p_e
    return 0.5 * p_e @ p_e + 0.5 * s @ K_P @ s


def H_o_formula(model, q, qdot, p_hat):
    """(21): ½‖p̂ − p‖² with p = T(q)p0 = M^{1/2}(q)q̇ (10)."""
    p = np.real(sqrtm(model.mass_matrix(q))) @ qdot
    return 0.5 * (p_hat - p) @ (p_hat - p)


def test_H_e_of_the_law_at_stated_states(arm):
    ctrl = ISSTrackingController(arm, PaperTrajectory(), alpha=ALPHA, K_p=K_P, K_d=3.0, kappa=2.0)
    ctrl.phi = 4.0
    for t, q, p_hat in [
        (0.7, np.array([0.3, -0.2]), np.array([0.5, 1.0])),
        (2.0, np.array([-1.0, 0.4]), np.array([-0.3, 0.2])),
    ]:
        x_p = p_hat - ctrl.phi * q
        out = ctrl.output(t, q, x_p)
        np.testing.assert_allclose(out.p_hat, p_hat, atol=1e-14)
        assert out.H_e == pytest.approx(H_e_formula(arm, t, q, p_hat), rel=1e-10)


def _check_run(arm, res):
    for k in range(0, len(res.t), 7):
        q, v, ph = res.q[k], res.qdot[k], res.p_hat[k]
        H_o = H_o_formula(arm, q, v, ph)
        H_e = H_e_formula(arm, res.t[k], q, ph)
        assert res.H_o[k] == pytest.approx(H_o, rel=1e-8, abs=1e-13)
        assert res.H_e[k] == pytest.approx(H_e, rel=1e-8, abs=1e-13)
        assert res.W[k] == pytest.approx(H_o + H_e, rel=1e-8, abs=1e-13)  # (40)


def test_W_H_o_H_e_of_simulate_and_simulate_sampled_follow_the_formulas(arm):
    kw = dict(
        q0=np.zeros(2), p0=[-1.0, 2.0], t_span=(0.0, 0.5), controller_init={"p_hat0": [0.2, 0.0]}
    )

    def ctrl():
        return ISSTrackingController(
            arm, PaperTrajectory(), alpha=ALPHA, K_p=K_P, K_d=3.0, kappa=2.0
        )

    _check_run(arm, simulate(ctrl(), **kw))
    _check_run(arm, simulate_sampled(ctrl(), rate=500, record_rate=100, **kw))


def test_iss_bound_uses_the_smallest_eigenvalue_of_M(arm):
    delta = np.array([1.0, 1.0])
    kappa = 5.0
    res = run_paper(kappa, delta, t_end=2.0)
    # constants computed here: m̲ = min λ_min(M) along the run (eq 2); the rate (34)-(35)
    alpha, K_p, K_d = 0.1, 6.0 * np.eye(2), 10.0 * np.eye(2)
    Q = np.block([[K_p, alpha * K_p], [alpha * K_p, np.eye(2) + alpha**2 * K_p]])
    m_min, rate = np.inf, np.inf
    for q in res.q:
        M = arm.mass_matrix(q)
        m_min = min(m_min, np.linalg.eigvalsh(M)[0])
        T = np.real(sqrtm(np.linalg.inv(M)))
        D = T @ arm.damping_matrix(q) @ T
        R = np.block([[alpha * T, np.zeros((2, 2))], [np.zeros((2, 2)), D + K_d]])
        QRQ = Q @ R @ Q
        rate = min(rate, 2 * np.linalg.eigvalsh(0.5 * (QRQ + QRQ.T))[0] / np.linalg.eigvalsh(Q)[-1])
    phi = min(kappa, rate)  # (43)
    gamma = np.linalg.norm(delta)
    bound = res.W[0] * np.exp(-phi * (res.t - res.t[0])) + gamma**2 / (2 * m_min * kappa * phi)
    assert res.meta["m_min"] == pytest.approx(m_min, rel=2e-2)
    np.testing.assert_allclose(res.meta["iss_bound"], bound, rtol=2e-2)
    assert np.all(res.W <= bound * 1.02)
