"""The control law (29), (32), (33), (39) against the paper's identities, evaluated independently.

At random states the time derivatives of H̃_e and H_o are computed from the TRUE plant
dynamics (Pinocchio ABA through the URDF model) and the observer's own flow, and compared
with the closed forms (34)/(38) and (21)/(22). This checks every sign, including the
∂p_d/∂q term whose sign line (38) misprints.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cached_model, rng_for

from isstrack_pin.control.iss_controller import ISSTrackingController, TrackingGains
from isstrack_pin.exceptions import ControllerError
from isstrack_pin.studies.analysis import dissipation_rate
from isstrack_pin.trajectories import PaperTrajectory, SinusoidTrajectory


def _true_pdot(model, q, qdot, tau):
    """ṗ for p = T⁻¹(q)q̇ from the plant's forward dynamics: Σᵢ q̇ᵢ ∂T⁻¹/∂qᵢ q̇ + T⁻¹q̈."""
    from isstrack_pin import momentum_geometry

    g = momentum_geometry(model, q)
    qddot = model.forward_dynamics(q, qdot, tau)
    return g.N(qdot) @ qdot + g.T_inv @ qddot


def _derivatives(model, ctrl, t, q, qdot, x_p):
    """(Ḣ̃_e, Ḣ_o, closed-form parts) along the closed loop with δ = 0."""
    out = ctrl.output(t, q, x_p)
    g = out.geometry
    gains = ctrl.gains
    p = g.T_inv @ qdot
    p_tilde = out.p_hat - p
    tau = model.input_matrix(q) @ out.u - model.damping_matrix(q) @ qdot
    pdot = _true_pdot(model, q, qdot, tau)
    phat_dot = out.xp_dot + ctrl.phi * qdot  # p̂ = x_p + φq
    _, qd_dot, qd_ddot = ctrl.trajectory.evaluate(t)
    pd_dot = g.N(qdot) @ qd_dot + g.T_inv @ qd_ddot  # d/dt T⁻¹(q)q̇_d
    xi = np.concatenate([out.q_e, out.p_e])
    xi_dot = np.concatenate([qdot - qd_dot, phat_dot - pd_dot])
    Q = gains.Q()
    He_dot = xi @ Q @ xi_dot
    Ho_dot = p_tilde @ (phat_dot - pdot)
    n = model.nv
    R = np.block([[gains.alpha * g.T, np.zeros((n, n))], [np.zeros((n, n)), g.D + gains.K_d]])
    He_dot_formula = -xi @ Q @ R @ Q @ xi + out.y_e @ p_tilde  # (38) with the sign of (30)/(33)
    Sb = g.S_bar(out.p_hat)
    Ho_dot_formula = (
        p_tilde @ (g.S(p) + Sb - g.D - ctrl.phi * g.T) @ p_tilde + p_tilde @ g.G @ out.u_o
    )  # (21)
    return He_dot, He_dot_formula, Ho_dot, Ho_dot_formula, out, p_tilde


@pytest.mark.parametrize("name", ["urdf_arm", "panda", "ur5"])
def test_storage_derivatives_match_closed_forms(name):
    model = cached_model(name)
    n = model.nv
    rng = rng_for(name, 7)
    center = model.neutral()
    traj = PaperTrajectory() if n == 2 else SinusoidTrajectory(center, 0.3, 0.3)
    for _ in range(3):
        K_p = np.diag(rng.uniform(1, 8, n))
        ctrl = ISSTrackingController(
            model,
            traj,
            alpha=rng.uniform(0.05, 0.5),
            K_p=K_p,
            K_d=rng.uniform(1, 10),
            kappa=rng.uniform(0.5, 5),
        )
        t = rng.uniform(0, 5)
        q = center + rng.uniform(-0.4, 0.4, n)
        qdot = rng.uniform(-1, 1, n)
        p_hat0 = rng.uniform(-1, 1, n)
        x_p = ctrl.reset(t, q, p_hat0=p_hat0)
        He_dot, He_f, Ho_dot, Ho_f, out, p_tilde = _derivatives(model, ctrl, t, q, qdot, x_p)
        scale = 1.0 + abs(He_dot) + abs(Ho_dot)
        assert He_dot == pytest.approx(He_f, abs=1e-8 * scale)
        assert Ho_dot == pytest.approx(Ho_f, abs=1e-8 * scale)
        # interconnection (39) cancels the cross terms: Ẇ ≤ −2κH_o − rate·H̃_e (41), δ = 0
        assert out.y_e @ p_tilde == pytest.approx(
            -(p_tilde @ out.geometry.G @ out.u_o), abs=1e-9 * scale
        )
        rate = dissipation_rate(out.geometry.T, out.geometry.D, ctrl.gains)
        H_o = 0.5 * p_tilde @ p_tilde
        assert ctrl.flow_margin(t, q, x_p) > 0
        assert He_dot + Ho_dot <= -2 * ctrl.gains.kappa * H_o - rate * out.H_e + 1e-9 * scale


def test_feedforward_is_exact_on_the_reference():
    """On q = q_d, p̂ = p = p_d the closed loop stays on the reference: the plant's
    acceleration equals q̈_d (Proposition 2 with zero errors)."""
    model = cached_model("urdf_arm")
    traj = PaperTrajectory()
    ctrl = ISSTrackingController(model, traj, kappa=2.0)
    for t in (0.3, 1.7, 4.0):
        qd, qd_dot, qd_ddot = traj.evaluate(t)
        from isstrack_pin import momentum_geometry

        p_d = momentum_geometry(model, qd).T_inv @ qd_dot
        x_p = ctrl.reset(t, qd, p_hat0=p_d)
        out = ctrl.output(t, qd, x_p)
        np.testing.assert_allclose(out.q_e, 0, atol=1e-15)
        np.testing.assert_allclose(out.p_e, 0, atol=1e-12)
        assert out.H_e == pytest.approx(0.0, abs=1e-20)
        tau = model.input_matrix(qd) @ out.u - model.damping_matrix(qd) @ qd_dot
        np.testing.assert_allclose(model.forward_dynamics(qd, qd_dot, tau), qd_ddot, atol=1e-9)
        np.testing.assert_allclose(out.u_o, 0, atol=1e-12)


def test_observer_input_is_minus_G_inverse_y_e():
    model = cached_model("urdf_arm")
    ctrl = ISSTrackingController(model, PaperTrajectory(), kappa=1.0)
    q = np.array([0.2, -0.3])
    x_p = ctrl.reset(0.5, q, p_hat0=[0.4, -0.1])
    out = ctrl.output(0.5, q, x_p)
    np.testing.assert_allclose(out.geometry.G @ out.u_o, -out.y_e, atol=1e-12)


def test_jump_keeps_estimate_and_restores_flow_set():
    model = cached_model("paper_arm")
    ctrl = ISSTrackingController(model, PaperTrajectory(), kappa=1.0)
    q = np.array([0.3, 0.1])
    x_p = ctrl.reset(0.0, q, p_hat0=[3.0, -2.0], phi0=0.0)
    assert ctrl.flow_margin(0.0, q, x_p) < 0
    p_hat_before = x_p + ctrl.phi * q
    x_new, k = ctrl.jump(0.0, q, x_p)
    assert k >= 1
    assert ctrl.phi == pytest.approx(k * 1.0)
    np.testing.assert_allclose(x_new + ctrl.phi * q, p_hat_before, atol=1e-14)
    assert ctrl.flow_margin(0.0, q, x_new) > 0
    # one jump fewer would not have been enough
    ctrl.set_discrete_state({"phi": (k - 1) * 1.0})
    assert ctrl.flow_margin(0.0, q, x_new + 1.0 * q) <= 0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"alpha": 0.0}, "alpha"),
        ({"alpha": -1.0}, "alpha"),
        ({"kappa": 0.0}, "kappa"),
        ({"kappa": float("nan")}, "kappa"),
        ({"K_p": -1.0}, "K_p"),
        ({"K_p": [[1.0, 2.0], [0.0, 1.0]]}, "symmetric"),
        ({"K_d": [1.0, 2.0, 3.0]}, "K_d"),
        ({"K_d": [[1.0, 0.0], [0.0, 0.0]]}, "positive definite"),
    ],
)
def test_bad_gains_raise_controller_error(kwargs, match):
    with pytest.raises(ControllerError, match=match):
        ISSTrackingController(cached_model("paper_arm"), PaperTrajectory(), **kwargs)


def test_gains_accept_scalars_vectors_and_matrices():
    g1 = TrackingGains.create(2, 0.1, 6.0, 10.0, 1.0)
    g2 = TrackingGains.create(2, 0.1, [6.0, 6.0], np.diag([10.0, 10.0]), 1.0)
    np.testing.assert_array_equal(g1.K_p, g2.K_p)
    np.testing.assert_array_equal(g1.K_d, g2.K_d)
    Q = g1.Q()
    assert Q.shape == (4, 4)
    np.testing.assert_allclose(Q[:2, 2:], 0.1 * 6 * np.eye(2))
    np.testing.assert_allclose(Q[2:, 2:], (1 + 0.01 * 6) * np.eye(2))


def test_paper_initial_phi_is_three_kappa():
    """Section 5.1: with q(0) = 0 and p̂(0) = 0 the smallest multiple of κ in C is 3κ."""
    for model in (cached_model("paper_arm"), cached_model("urdf_arm")):
        for kappa in (1.0, 5.0, 10.0):
            ctrl = ISSTrackingController(model, PaperTrajectory(), kappa=kappa)
            x_p = ctrl.reset(0.0, [0.0, 0.0])
            assert ctrl.phi == pytest.approx(3 * kappa)
            np.testing.assert_array_equal(x_p, [0.0, 0.0])
            assert ctrl.flow_margin(0.0, np.zeros(2), x_p) > 0
            ctrl.set_discrete_state({"phi": 2 * kappa})
            assert ctrl.flow_margin(0.0, np.zeros(2), x_p) <= 0


def _rk4(f, y, h):
    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_sampled_data_step_at_1khz_matches_the_continuous_loop():
    """step(t, q) in a 1 kHz loop (ZOH torque, plant integrated by RK4 in between)
    tracks like the continuous-time closed loop."""
    from isstrack_pin.simulation.continuous import simulate

    model = cached_model("paper_arm")
    q0, p0 = np.zeros(2), np.array([-1.0, 2.0])
    cont = simulate(
        ISSTrackingController(model, PaperTrajectory(), kappa=5.0),
        q0=q0,
        p0=p0,
        t_span=(0.0, 5.0),
        rtol=1e-9,
        atol=1e-12,
    )
    ctrl = ISSTrackingController(model, PaperTrajectory(), kappa=5.0)
    dt = 1e-3
    y = np.concatenate([q0, np.linalg.solve(model.mass_matrix(q0), p0)])
    ctrl.reset(0.0, q0)
    errors = {}
    for k in range(5001):
        t = k * dt
        u = ctrl.step(t, y[:2])  # positions only
        if k % 1000 == 0:
            errors[round(t)] = np.linalg.norm(y[:2] - PaperTrajectory().evaluate(t)[0])

        def f(z, u=u):
            tau = model.input_matrix(z[:2]) @ u - model.damping_matrix(z[:2]) @ z[2:]
            return np.concatenate([z[2:], model.forward_dynamics(z[:2], z[2:], tau)])

        y = _rk4(f, y, dt)
    for sec, err in errors.items():
        i = int(np.flatnonzero(np.isclose(cont.t, sec))[0])
        assert err == pytest.approx(cont.qe_norm[i], rel=0.05, abs=1e-4)
    assert errors[5] < 0.05 * errors[0]


def test_step_rejects_bad_use():
    ctrl = ISSTrackingController(cached_model("paper_arm"), PaperTrajectory(), kappa=1.0)
    with pytest.raises(ControllerError, match="reset"):
        ctrl.step(0.0, [0.0, 0.0])
    ctrl.reset(0.0, [0.0, 0.0])
    ctrl.step(0.001, [0.0, 0.0])
    with pytest.raises(ControllerError, match="increasing"):
        ctrl.step(0.0, [0.0, 0.0])
    from isstrack_pin.exceptions import ConfigurationError

    with pytest.raises(ConfigurationError, match="NaN"):
        ctrl.step(0.002, [np.nan, 0.0])
    u = ctrl.step(0.002, [0.01, 0.0])
    assert u.shape == (2,) and np.all(np.isfinite(u))


def test_controller_pickles_for_parallel_sweeps():
    """Sweeps on all cores or a Dask cluster ship controllers to workers by pickle."""
    import pickle

    model = cached_model("panda")
    ref = SinusoidTrajectory(model.neutral(), 0.3, 0.3)
    ctrl = ISSTrackingController(model, ref, kappa=3.0)
    q = model.neutral() + 0.1
    x_p = ctrl.reset(0.0, q, p_hat0=np.linspace(-0.2, 0.2, 7))
    clone = pickle.loads(pickle.dumps(ctrl))
    assert clone.phi == ctrl.phi
    np.testing.assert_array_equal(clone.output(0.4, q, x_p).u, ctrl.output(0.4, q, x_p).u)
    assert clone.model.gravity == pytest.approx(9.81)


def test_several_jumps_at_once_leave_p_hat_unchanged(get_model):
    """(19): each jump maps (x_p, φ) to (x_p − κq, φ + κ), so k jumps at one instant subtract
    kκq and p̂ = x_p + φq is unchanged, however many (Panda from φ = 0: several)."""
    model = get_model("panda")
    ctrl = ISSTrackingController(model, SinusoidTrajectory(model.neutral(), 0.1, 0.2), kappa=2.0)
    q = model.neutral() + 0.2
    p_hat = np.linspace(-1.0, 1.5, model.nv)
    ctrl.reset(0.0, q, p_hat0=p_hat, phi0=0.0)
    x_new, k = ctrl.jump(0.0, q, ctrl.x_p)
    assert k >= 2 and ctrl.phi == k * 2.0
    np.testing.assert_allclose(x_new + ctrl.phi * q, p_hat, rtol=0, atol=1e-12)
