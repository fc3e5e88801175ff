"""The hybrid momentum observer (19)–(20) on its own, as a velocity estimator for another
controller."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cached_model

from isstrack_pin import momentum_geometry
from isstrack_pin.control.interface import PositionFeedbackController
from isstrack_pin.control.observer import HybridMomentumObserver
from isstrack_pin.exceptions import ControllerError
from isstrack_pin.simulation.continuous import simulate


class ObserverPD(PositionFeedbackController):
    """Regulation with gravity compensation and PD on the observer's velocity estimate T p̂.

    A minimal baseline-style controller: it sees (t, q) only and carries the observer's
    state x_p (continuous) and φ (discrete).
    """

    def __init__(self, model, q_ref, kappa, kp=20.0, kd=5.0):
        self.model, self.nv, self.n_states = model, model.nv, model.nv
        self.q_ref, self.kp, self.kd = np.asarray(q_ref, float), kp, kd
        self.observer = HybridMomentumObserver(kappa)
        self.phi = 0.0
        self.seen: list[tuple] = []

    def reset(self, t0, q0, p_hat0=None):
        g = momentum_geometry(self.model, q0)
        x_p, self.phi = self.observer.initial_state(
            g, np.zeros(self.nv) if p_hat0 is None else p_hat0, q0
        )
        return x_p

    def _u(self, g, q, p_hat):
        qdot_hat = self.observer.velocity_estimate(g, p_hat)
        return np.linalg.solve(
            g.terms.G0, g.grad_V - self.kp * (q - self.q_ref) - self.kd * qdot_hat
        )

    def evaluate(self, t, q, x_c):
        self.seen.append((t, q.copy()))
        g = momentum_geometry(self.model, q)
        p_hat = self.observer.estimate(x_c, self.phi, q)
        u = self._u(g, q, p_hat)
        return u, self.observer.derivative(g, p_hat, self.phi, g.G @ u)

    def flow_margin(self, t, q, x_c):
        g = momentum_geometry(self.model, q)
        return self.observer.flow_margin(g, self.observer.estimate(x_c, self.phi, q), self.phi)

    def jump(self, t, q, x_c):
        x_c, self.phi = self.observer.jump(x_c, self.phi, q)
        return x_c, 1

    @property
    def is_hybrid(self):
        return True

    def diagnostics(self, t, q, x_c):
        return {"p_hat": self.observer.estimate(x_c, self.phi, q)}

    def discrete_state(self):
        return {"phi": self.phi}

    def set_discrete_state(self, state):
        self.phi = state["phi"]


@pytest.mark.parametrize("name, kappa", [("urdf_arm", 2.0), ("ur5", 3.0)])
def test_observer_estimates_momentum_from_positions_only(name, kappa):
    """Proposition 1(c) with u_o = 0, δ = 0: ‖p̃(t)‖ ≤ ‖p̃(0)‖ e^{−κt/2} (23), p̃ → 0."""
    model = cached_model(name)
    n = model.nv
    q0 = model.neutral() + 0.3
    ctrl = ObserverPD(model, model.neutral(), kappa)
    p0 = np.linspace(-0.5, 0.5, n) * (np.trace(model.mass_matrix(q0)) / n)
    res = simulate(ctrl, q0=q0, p0=p0, t_span=(0.0, 4.0), rtol=1e-9, atol=1e-11, sample_rate=50)
    err = np.linalg.norm(res.p_tilde, axis=1)
    assert err[0] > 0.1
    bound = err[0] * np.exp(-0.5 * kappa * (res.t - res.t[0]))
    assert np.all(err <= bound * (1 + 1e-6) + 1e-8)
    assert err[-1] < 1e-2 * err[0]
    # the controller received nothing but (t, q): every q it saw is the plant's configuration
    t_seen = np.array([s[0] for s in ctrl.seen])
    assert t_seen.min() >= 0.0 and len(ctrl.seen) > 100
    for _, q in ctrl.seen[:: max(1, len(ctrl.seen) // 20)]:
        assert q.shape == (n,)
    # velocity estimate T p̂ equals the true velocity at the end
    g = momentum_geometry(model, res.q[-1])
    np.testing.assert_allclose(
        g.T @ res.p_hat[-1], res.qdot[-1], atol=1e-2 * np.abs(res.qdot[0]).max() + 1e-6
    )


def test_flow_margin_and_jump_map():
    model = cached_model("paper_arm")
    obs = HybridMomentumObserver(kappa=2.0)
    q = np.array([0.4, -0.2])
    g = momentum_geometry(model, q)
    p_hat = np.array([1.5, -0.7])
    Sb = g.S_bar(p_hat)
    for phi in (0.0, 3.0, 10.0):
        expected = np.linalg.eigvalsh(phi * g.T - 0.5 * (Sb + Sb.T)).min() - 2.0
        assert obs.flow_margin(g, p_hat, phi) == pytest.approx(expected, abs=1e-12)
    x_p = p_hat - 3.0 * q
    x_new, phi_new = obs.jump(x_p, 3.0, q)
    assert phi_new == 5.0
    np.testing.assert_allclose(obs.estimate(x_new, phi_new, q), p_hat, atol=1e-15)
    # margin grows by at least κ λ_min(T) per jump
    assert (
        obs.flow_margin(g, p_hat, phi_new) - obs.flow_margin(g, p_hat, 3.0)
        >= 2.0 * np.linalg.eigvalsh(g.T).min() - 1e-12
    )  # Weyl


def test_initial_state_smallest_multiple():
    model = cached_model("paper_arm")
    obs = HybridMomentumObserver(kappa=0.5)
    q0 = np.array([0.1, 0.2])
    g = momentum_geometry(model, q0)
    p_hat0 = np.array([4.0, -3.0])
    x_p, phi = obs.initial_state(g, p_hat0, q0)
    k = round(phi / 0.5)
    assert phi == pytest.approx(0.5 * k)
    assert obs.flow_margin(g, p_hat0, phi) > 0
    assert obs.flow_margin(g, p_hat0, phi - 0.5) <= 0
    np.testing.assert_allclose(x_p + phi * q0, p_hat0)


@pytest.mark.parametrize("kappa", [0.0, -1.0, float("inf"), "x"])
def test_bad_kappa(kappa):
    with pytest.raises(ControllerError, match="kappa"):
        HybridMomentumObserver(kappa)


# a slider of mass 1 along a horizontal axis: M = T = 1 exactly, S̄ = 0 (n = 1), ∇V = 0
UNIT_MASS = """<robot name="slider"><link name="base"/><link name="cart"><inertial>
<mass value="1"/><origin xyz="0 0 0"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>
</inertial></link><joint name="x" type="prismatic"><parent link="base"/><child link="cart"/>
<axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="100" velocity="10"/></joint></robot>"""


def test_strictly_inside_the_flow_set_on_its_boundary():
    """1-DOF unit mass: the margin λ_min(φT − symm S̄) − κ is φ − κ, exactly 0 at φ = κ. The
    boundary belongs to C (20), but "strictly inside C" (the initial gain of section 5.1, the
    state after a jump) needs φ(0) = 2κ at p̂ = 0."""
    from isstrack_pin import load_robot

    model = load_robot(UNIT_MASS)
    q0 = np.array([0.3])
    g = momentum_geometry(model, q0)
    assert g.T[0, 0] == 1.0 and g.S_bar(np.array([2.0]))[0, 0] == 0.0
    kappa = 0.75
    obs = HybridMomentumObserver(kappa)
    assert obs.flow_margin(g, np.zeros(1), kappa) == 0.0  # on the boundary
    x_p, phi = obs.initial_state(g, np.zeros(1), q0)
    assert phi == 2 * kappa
    np.testing.assert_array_equal(x_p, -2 * kappa * q0)
    assert obs.jumps_to_flow_set(g, np.zeros(1), kappa) == 1  # strictly: one more
    assert obs.jumps_to_flow_set(g, np.zeros(1), kappa, strict=False) == 0
    assert obs.jumps_to_flow_set(g, np.zeros(1), 0.0, strict=False) == 1
