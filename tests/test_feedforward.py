"""The nominal input u_d of eq (57), against the closed form of the paper's 2-link arm."""

from __future__ import annotations

import numpy as np

from isstrack_pin.control.feedforward import nominal_input
from isstrack_pin.trajectories import PaperTrajectory, SinusoidTrajectory

# Table 2
M1 = M2 = 3.0
L1 = L2 = 1.0
J1 = J2 = 3.0 / 12.0
D1 = D2 = 1.0
G = 9.8


def closed_form_nominal_input(t: float) -> np.ndarray:
    """u_d = G0⁻¹[M q̈_d + C q̇_d + D0 q̇_d + ∇V(q_d)] from eqs (51)-(54), (56) corrected."""
    q = np.array([np.sin(t), np.cos(2 * t)])
    qd = np.array([np.cos(t), -2 * np.sin(2 * t)])
    qdd = np.array([-np.sin(t), -4 * np.cos(2 * t)])
    m12 = 0.5 * L1 * L2 * M2 * np.cos(q[0] - q[1])
    M = np.array([[J1 + 0.25 * M1 * L1**2 + M2 * L1**2, m12], [m12, J2 + 0.25 * M2 * L2**2]])
    c = 0.5 * L1 * L2 * M2 * np.sin(q[0] - q[1])
    C = c * np.array([[0.0, qd[1]], [-qd[0], 0.0]])
    grad_V = np.array([(M2 + 0.5 * M1) * G * L1 * np.cos(q[0]), 0.5 * M2 * G * L2 * np.cos(q[1])])
    G0 = np.array([[1.0, -1.0], [0.0, 1.0]])
    D0 = np.array([[D1 + D2, -D2], [-D2, D2]])
    return np.linalg.solve(G0, M @ qdd + C @ qd + D0 @ qd + grad_V)


NOMINAL_TIMES = np.array([0.0, 0.3, 1.1, 2.0, 4.2, 7.7])


def test_nominal_input_on_paper_arm(get_model):
    ud = nominal_input(get_model("paper_arm"), PaperTrajectory(), NOMINAL_TIMES)
    assert ud.shape == (len(NOMINAL_TIMES), 2)
    expected = np.array([closed_form_nominal_input(t) for t in NOMINAL_TIMES])
    np.testing.assert_allclose(ud, expected, rtol=1e-12, atol=1e-12)


def test_nominal_input_at_t0_by_hand(get_model):
    """t = 0: q_d = [0, 1], q̇_d = [1, 0], q̈_d = [0, -4]; an independent spot value."""
    s, c1 = np.sin(-1.0), np.cos(-1.0)
    M12 = 1.5 * c1
    Cqd = 1.5 * s * np.array([0.0, -1.0])  # c·[θ̇₂², −θ̇₁²] with θ̇ = [1, 0]
    f = (
        np.array([M12 * -4.0, 1.0 * -4.0])
        + Cqd
        + np.array([2.0, -1.0])
        + np.array([4.5 * 9.8, 1.5 * 9.8 * np.cos(1.0)])
    )
    expected = np.array([f[0] + f[1], f[1]])  # G0⁻¹ = [[1, 1], [0, 1]]
    ud = nominal_input(get_model("paper_arm"), PaperTrajectory(), 0.0)
    np.testing.assert_allclose(ud[0], expected, rtol=1e-13)


def test_nominal_input_urdf_equals_paper_arm(get_model):
    a = nominal_input(get_model("urdf_arm"), PaperTrajectory(), NOMINAL_TIMES)
    b = nominal_input(get_model("paper_arm"), PaperTrajectory(), NOMINAL_TIMES)
    np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11)


def test_nominal_input_holds_gravity_at_rest(get_model):
    """A constant reference needs exactly G0⁻¹∇V(q_d) (Pinocchio's 7-DOF Panda)."""
    panda = get_model("panda")
    q = panda.neutral()
    ud = nominal_input(panda, SinusoidTrajectory(q, amplitude=0.0), [0.0, 1.0])
    expected = np.linalg.solve(panda.input_matrix(q), panda.potential_gradient(q))
    np.testing.assert_allclose(ud, np.vstack([expected, expected]), rtol=1e-10, atol=1e-10)
