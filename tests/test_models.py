"""Model terms: the paper's 2-link arm (section 5.1) in closed form, reparametrize, Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from isstrack_pin import IsstrackError, IsstrackWarning, RobotModel, load_robot, reparametrize
from isstrack_pin.exceptions import ConfigurationError, ModelError
from isstrack_pin.models import PAPER_P, PaperArm, PinocchioModel, ReparametrizedModel
from isstrack_pin.models.robots import TESTED_ROBOTS

P = np.array([[1.0, 0.0], [-1.0, 1.0]])  # r = Pθ (relative joint angles from absolute ones)

#: Table 2 of the paper, g = 9.8.
TABLE2 = dict(m1=3.0, m2=3.0, l1=1.0, l2=1.0, J1=3.0 / 12.0, J2=3.0 / 12.0, d1=1.0, d2=1.0, g=9.8)
#: Deliberately unequal parameters, so that a swapped parameter shows.
ODD = dict(m1=2.0, m2=1.5, l1=0.8, l2=0.6, J1=0.1, J2=0.05, d1=0.3, d2=0.7, g=9.81)


# ---- closed forms of section 5.1, written out independently of PaperArm ------------------
def closed_M(th, m1, m2, l1, l2, J1, J2, **_):
    """Eq (51)."""
    m12 = 0.5 * l1 * l2 * m2 * np.cos(th[0] - th[1])
    return np.array([[J1 + 0.25 * m1 * l1**2 + m2 * l1**2, m12], [m12, J2 + 0.25 * m2 * l2**2]])


def closed_dM(th, m2, l1, l2, **_):
    """∂(51)/∂θ₁ and ∂(51)/∂θ₂: only the off-diagonal entry depends on θ."""
    s = 0.5 * l1 * l2 * m2 * np.sin(th[0] - th[1])
    off = np.array([[0.0, 1.0], [1.0, 0.0]])
    return np.array([-s * off, s * off])


def closed_V(th, m1, m2, l1, l2, g, **_):
    """Eq (52)."""
    return m2 * g * (l1 * np.sin(th[0]) + 0.5 * l2 * np.sin(th[1])) + 0.5 * m1 * g * l1 * np.sin(
        th[0]
    )


def closed_grad_V(th, m1, m2, l1, l2, g, **_):
    """Gradient of eq (52)."""
    return np.array(
        [
            m2 * g * l1 * np.cos(th[0]) + 0.5 * m1 * g * l1 * np.cos(th[0]),
            0.5 * m2 * g * l2 * np.cos(th[1]),
        ]
    )


def closed_G0(**_):
    """Eq (53)."""
    return np.array([[1.0, -1.0], [0.0, 1.0]])


def closed_D0(d1, d2, **_):
    """Eq (53)."""
    return np.array([[d1 + d2, -d2], [-d2, d2]])


def closed_C(th, thd, m2, l1, l2, **_):
    """The 2-link Coriolis matrix, eq (56) with its misprints corrected (sine, minus sign)."""
    c = 0.5 * l1 * l2 * m2 * np.sin(th[0] - th[1])
    return c * np.array([[0.0, thd[1]], [-thd[0], 0.0]])


def thetas(seed: int, k: int = 6) -> list:
    rng = np.random.default_rng(seed)
    return [rng.uniform(-np.pi, np.pi, 2) for _ in range(k)]


@pytest.fixture(scope="module")
def urdf_arm() -> ReparametrizedModel:
    return reparametrize(load_robot("two_link_vertical", gravity=9.8), PAPER_P)


@pytest.fixture(scope="module")
def paper_arm() -> PaperArm:
    return PaperArm()


# ---- the closed forms themselves ---------------------------------------------------------
@pytest.mark.parametrize("th", thetas(1))
def test_closed_forms_are_self_consistent(th):
    """The derivatives written above are the derivatives of (51) and (52) (central FD)."""
    h = 1e-6
    E = np.eye(2)
    fd_M = np.array(
        [(closed_M(th + h * e, **TABLE2) - closed_M(th - h * e, **TABLE2)) / (2 * h) for e in E]
    )
    fd_V = np.array(
        [(closed_V(th + h * e, **TABLE2) - closed_V(th - h * e, **TABLE2)) / (2 * h) for e in E]
    )
    np.testing.assert_allclose(closed_dM(th, **TABLE2), fd_M, atol=1e-8)
    np.testing.assert_allclose(closed_grad_V(th, **TABLE2), fd_V, atol=1e-7)
    # Ṁ = C + Cᵀ and C(q, q̇)q̇ = Ṁq̇ - ½[q̇ᵀ ∂M/∂qᵢ q̇]ᵢ for the corrected eq (56)
    thd = np.array([0.7, -1.3])
    dM = closed_dM(th, **TABLE2)
    Mdot = np.tensordot(thd, dM, axes=1)
    C = closed_C(th, thd, **TABLE2)
    np.testing.assert_allclose(C + C.T, Mdot, atol=1e-14)
    np.testing.assert_allclose(
        C @ thd, Mdot @ thd - 0.5 * np.einsum("j,ijk,k->i", thd, dM, thd), atol=1e-14
    )


def test_table2_numbers():
    """With Table 2, M(0) = [[4, 1.5], [1.5, 1]] and ∇V(0) = g·[4.5, 1.5]."""
    np.testing.assert_allclose(
        closed_M(np.zeros(2), **TABLE2), [[4.0, 1.5], [1.5, 1.0]], rtol=1e-15
    )
    np.testing.assert_allclose(
        closed_grad_V(np.zeros(2), **TABLE2), [4.5 * 9.8, 1.5 * 9.8], rtol=1e-15
    )
    np.testing.assert_allclose(
        PaperArm().mass_matrix([0.0, 0.0]), [[4.0, 1.5], [1.5, 1.0]], rtol=1e-15
    )


# ---- PaperArm ----------------------------------------------------------------------------
@pytest.mark.parametrize("params", [TABLE2, ODD], ids=["table2", "odd"])
@pytest.mark.parametrize("th", thetas(2, 4))
def test_paper_arm_against_closed_form(params, th):
    arm = PaperArm(**params)
    assert arm.nv == 2
    np.testing.assert_allclose(arm.mass_matrix(th), closed_M(th, **params), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(arm.mass_matrix_derivatives(th), closed_dM(th, **params), atol=1e-14)
    np.testing.assert_allclose(arm.potential(th), closed_V(th, **params), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(
        arm.potential_gradient(th), closed_grad_V(th, **params), rtol=1e-14, atol=1e-13
    )
    np.testing.assert_array_equal(arm.input_matrix(th), closed_G0())
    np.testing.assert_allclose(arm.damping_matrix(th), closed_D0(**params), rtol=1e-15)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(m1=-3.0), "m1"),
        (dict(l2=0.0), "l2"),
        (dict(J1=float("nan")), "J1"),
        (dict(d2=-1.0), "d2"),
        (dict(g=float("inf")), "g"),
    ],
)
def test_paper_arm_rejects_bad_parameters(kwargs, fragment):
    with pytest.raises(ConfigurationError, match=fragment):
        PaperArm(**kwargs)


# ---- the URDF arm in absolute angles (reparametrize + Pinocchio) -------------------------
def test_urdf_arm_is_a_reparametrization(urdf_arm):
    assert isinstance(urdf_arm, ReparametrizedModel)
    assert isinstance(urdf_arm.base, PinocchioModel)
    np.testing.assert_array_equal(urdf_arm.P, P)
    assert urdf_arm.base.gravity == pytest.approx(9.8, rel=1e-15)
    assert urdf_arm.joint_names == ("theta1", "theta2")


@pytest.mark.parametrize("th", thetas(3))
def test_urdf_arm_against_closed_form(urdf_arm, th):
    """M (51), ∂M/∂θ, V (52), ∇V, G0 and D0 (53) from the URDF through r = Pθ."""
    np.testing.assert_allclose(
        urdf_arm.mass_matrix(th), closed_M(th, **TABLE2), rtol=1e-13, atol=1e-13
    )
    np.testing.assert_allclose(
        urdf_arm.mass_matrix_derivatives(th), closed_dM(th, **TABLE2), atol=1e-13
    )
    np.testing.assert_allclose(
        urdf_arm.potential(th), closed_V(th, **TABLE2), rtol=1e-13, atol=1e-12
    )
    np.testing.assert_allclose(
        urdf_arm.potential_gradient(th), closed_grad_V(th, **TABLE2), rtol=1e-13, atol=1e-12
    )
    np.testing.assert_allclose(urdf_arm.input_matrix(th), closed_G0(), atol=1e-15)
    np.testing.assert_allclose(urdf_arm.damping_matrix(th), closed_D0(**TABLE2), atol=1e-15)
    t = urdf_arm.terms(th)
    np.testing.assert_allclose(t.M, closed_M(th, **TABLE2), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(t.dM, closed_dM(th, **TABLE2), atol=1e-13)
    np.testing.assert_allclose(t.grad_V, closed_grad_V(th, **TABLE2), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(t.G0, closed_G0(), atol=1e-15)
    np.testing.assert_allclose(t.D0, closed_D0(**TABLE2), atol=1e-15)
    np.testing.assert_array_equal(t.q, th)


@pytest.mark.parametrize("th", thetas(4))
def test_urdf_arm_equals_paper_arm(urdf_arm, paper_arm, th):
    """Machine precision: the URDF and the paper's equations describe the same arm."""
    a, b = urdf_arm.terms(th), paper_arm.terms(th)
    tol = dict(rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(a.M, b.M, **tol)
    np.testing.assert_allclose(a.dM, b.dM, **tol)
    np.testing.assert_allclose(a.grad_V, b.grad_V, **tol)
    np.testing.assert_allclose(a.G0, b.G0, **tol)
    np.testing.assert_allclose(a.D0, b.D0, **tol)
    np.testing.assert_allclose(urdf_arm.potential(th), paper_arm.potential(th), **tol)


@pytest.mark.parametrize("d1, d2", [(0.3, 0.7), (2.0, 0.0)])
def test_urdf_arm_damping_override_maps_like_eq53(d1, d2):
    """Joint damping diag(d1, d2) in r becomes D0 of eq (53) in θ (= Pᵀ diag(d1, d2) P)."""
    arm = reparametrize(load_robot("two_link_vertical", gravity=9.8, damping=[d1, d2]), PAPER_P)
    np.testing.assert_allclose(arm.damping_matrix(np.zeros(2)), closed_D0(d1=d1, d2=d2), atol=1e-15)
    np.testing.assert_allclose(
        arm.damping_matrix(np.zeros(2)), PaperArm(d1=d1, d2=d2).damping_matrix(None)
    )


@pytest.mark.parametrize("th", thetas(5, 4))
@pytest.mark.parametrize("thd", [np.array([0.7, -1.3]), np.array([-2.0, 0.4])])
def test_pinocchio_coriolis_against_corrected_eq56(urdf_arm, th, thd):
    """Pinocchio's C in relative angles, mapped to θ: C_θ = Pᵀ C_r(Pθ, Pθ̇) P."""
    C_r = urdf_arm.base.coriolis_matrix(P @ th, P @ thd)
    C_theta = P.T @ C_r @ P
    expected = closed_C(th, thd, **TABLE2)
    np.testing.assert_allclose(C_theta, expected, atol=1e-13)
    # the misprinted eq (56) (cosine, no minus sign) is not what Pinocchio computes
    c = 0.5 * np.cos(th[0] - th[1]) * 3.0
    misprint = np.array([[0.0, c * thd[1]], [c * thd[0], 0.0]])
    assert np.abs(C_theta - misprint).max() > 1e-3


@pytest.mark.parametrize("th", thetas(6, 4))
@pytest.mark.parametrize("thd", [np.array([0.7, -1.3]), np.array([-2.0, 0.4])])
def test_christoffel_coriolis_against_corrected_eq56(paper_arm, urdf_arm, th, thd):
    """The generic RobotModel.coriolis_matrix (Christoffel symbols) on PaperArm and on the
    reparametrized URDF arm."""
    expected = closed_C(th, thd, **TABLE2)
    np.testing.assert_allclose(paper_arm.coriolis_matrix(th, thd), expected, atol=1e-14)
    np.testing.assert_allclose(urdf_arm.coriolis_matrix(th, thd), expected, atol=1e-13)
    np.testing.assert_allclose(
        PaperArm(**ODD).coriolis_matrix(th, thd), closed_C(th, thd, **ODD), atol=1e-14
    )


@pytest.mark.parametrize("seed", range(4))
def test_forward_dynamics_aba_vs_generic(paper_arm, urdf_arm, seed):
    """θ̈ from ABA (through r = Pθ) = PaperArm's generic one = M⁻¹(τ - Cθ̇ - ∇V) in closed form."""
    rng = np.random.default_rng(700 + seed)
    th = rng.uniform(-np.pi, np.pi, 2)
    thd = rng.uniform(-2, 2, 2)
    tau = rng.uniform(-30, 30, 2)
    expected = np.linalg.solve(
        closed_M(th, **TABLE2),
        tau - closed_C(th, thd, **TABLE2) @ thd - closed_grad_V(th, **TABLE2),
    )
    aba = urdf_arm.forward_dynamics(th, thd, tau)
    generic = paper_arm.forward_dynamics(th, thd, tau)
    np.testing.assert_allclose(aba, expected, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(generic, expected, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(aba, generic, rtol=1e-11, atol=1e-11)


def test_forward_dynamics_at_rest_is_free_fall(urdf_arm):
    """At θ = 0, θ̇ = 0, τ = ∇V(0) the arm is in equilibrium; with τ = 0 it falls (θ̈ < 0 for θ₁)."""
    th = np.zeros(2)
    np.testing.assert_allclose(
        urdf_arm.forward_dynamics(th, np.zeros(2), closed_grad_V(th, **TABLE2)),
        [0.0, 0.0],
        atol=1e-12,
    )
    acc = urdf_arm.forward_dynamics(th, np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(
        acc, -np.linalg.solve(closed_M(th, **TABLE2), closed_grad_V(th, **TABLE2)), rtol=1e-12
    )
    assert acc[0] < 0


@pytest.mark.parametrize("th", thetas(8, 3))
def test_tool_frame_position(urdf_arm, th):
    """URDF forward kinematics: the tool is at l₁(cos θ₁, sin θ₁) + l₂(cos θ₂, sin θ₂) in x-z."""
    base = urdf_arm.base
    assert base.end_effector_frame() == "tool"
    expected = [np.cos(th[0]) + np.cos(th[1]), 0.0, np.sin(th[0]) + np.sin(th[1])]
    np.testing.assert_allclose(base.frame_position(P @ th, "tool"), expected, atol=1e-14)


def test_frame_position_unknown_frame(urdf_arm):
    with pytest.raises(ModelError, match=r"no frame named 'nope'.*tool"):
        urdf_arm.base.frame_position([0.0, 0.0], "nope")


# ---- reparametrize with a general P ------------------------------------------------------
@pytest.fixture(scope="module")
def ur5_general_P(get_model):
    rng = np.random.default_rng(11)
    Pg = np.eye(6) + 0.4 * rng.standard_normal((6, 6))
    assert abs(np.linalg.det(Pg)) > 0.1
    return get_model("ur5"), Pg, reparametrize(get_model("ur5"), Pg)


def test_reparametrize_general_P_terms(ur5_general_P):
    base, Pg, model = ur5_general_P
    rng = np.random.default_rng(12)
    h = 1e-6
    for _ in range(2):
        th = rng.uniform(-1, 1, 6)
        r = Pg @ th
        t = model.terms(th)
        np.testing.assert_allclose(t.M, Pg.T @ base.mass_matrix(r) @ Pg, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(t.M, model.mass_matrix(th), rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(
            t.grad_V, Pg.T @ base.potential_gradient(r), rtol=1e-13, atol=1e-12
        )
        np.testing.assert_allclose(t.G0, Pg.T, atol=1e-15)
        np.testing.assert_allclose(t.D0, Pg.T @ base.damping_matrix(r) @ Pg, atol=1e-15)
        assert model.potential(th) == pytest.approx(base.potential(r), rel=1e-15)
        # chain rule of ∂M/∂θ (non-triangular P) and ∇V against central differences in θ
        E = np.eye(6)
        fd_M = np.array(
            [(model.mass_matrix(th + h * e) - model.mass_matrix(th - h * e)) / (2 * h) for e in E]
        )
        fd_V = np.array(
            [(model.potential(th + h * e) - model.potential(th - h * e)) / (2 * h) for e in E]
        )
        np.testing.assert_allclose(t.dM, fd_M, atol=1e-6 * np.abs(t.dM).max())
        np.testing.assert_allclose(model.mass_matrix_derivatives(th), t.dM, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(t.grad_V, fd_V, atol=1e-6 * np.abs(t.grad_V).max())


def test_reparametrize_general_P_forward_dynamics(ur5_general_P):
    base, Pg, model = ur5_general_P
    rng = np.random.default_rng(13)
    th, thd, tau = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(-5, 5, 6)
    acc = model.forward_dynamics(th, thd, tau)
    # M_θ θ̈ + C_θ θ̇ + ∇V_θ = τ with the generic (Christoffel) C of the reparametrized model
    residual = (
        model.mass_matrix(th) @ acc
        + model.coriolis_matrix(th, thd) @ thd
        + model.potential_gradient(th)
        - tau
    )
    assert np.abs(residual).max() < 1e-10 * max(1.0, np.abs(tau).max())
    np.testing.assert_allclose(
        Pg @ acc, base.forward_dynamics(Pg @ th, Pg @ thd, np.linalg.solve(Pg.T, tau))
    )


def test_reparametrize_coordinates_and_limits(ur5_general_P, urdf_arm):
    _, Pg, model = ur5_general_P
    th = np.linspace(-1, 1, 6)
    np.testing.assert_allclose(model.to_base(th), Pg @ th, rtol=1e-15)
    np.testing.assert_allclose(model.from_base(model.to_base(th)), th, atol=1e-14)
    batch = np.stack([th, -th])
    np.testing.assert_allclose(model.to_base(batch), batch @ Pg.T, rtol=1e-15)
    # limits are checked on r = Pθ: θ = (3, 3) is fine for both joints, r = (3, 0)
    assert urdf_arm.joints_outside_limits([3.0, 3.0]) == []
    # θ = (3, -3) gives r₂ = -6, beyond joint2's ±π
    assert urdf_arm.joints_outside_limits([3.0, -3.0]) == ["joint2"]
    assert urdf_arm.joints_outside_limits([-3.5, -3.5]) == ["joint1"]


@pytest.mark.parametrize(
    "Pbad, fragment",
    [
        ([[1.0, 2.0], [2.0, 4.0]], "invertible"),
        (np.eye(3), "shape"),
        ([[1.0, np.nan], [0.0, 1.0]], "NaN"),
    ],
)
def test_reparametrize_rejects_bad_P(Pbad, fragment):
    with pytest.raises(ConfigurationError, match=fragment):
        reparametrize(PaperArm(), Pbad)


def test_reparametrize_joint_names():
    assert reparametrize(PaperArm(), np.eye(2), ("a", "b")).joint_names == ("a", "b")
    with pytest.raises(ConfigurationError, match="2 entries"):
        reparametrize(PaperArm(), np.eye(2), ("a", "b", "c"))


# ---- PinocchioModel terms on every example robot -----------------------------------------
@pytest.mark.parametrize("name", TESTED_ROBOTS)
def test_pinocchio_terms_consistent(get_model, sample_q, name):
    robot = get_model(name)
    assert isinstance(robot, PinocchioModel)
    n = robot.nv
    assert len(robot.joint_names) == n
    for q in sample_q(robot, name, k=2, salt=1):
        t = robot.terms(q)
        assert t.M.shape == (n, n) and t.dM.shape == (n, n, n) and t.grad_V.shape == (n,)
        np.testing.assert_array_equal(t.M, t.M.T)
        assert np.linalg.eigvalsh(t.M)[0] > 0
        np.testing.assert_allclose(t.M, robot.mass_matrix(q), rtol=0, atol=0)
        # terms() takes ∂M/∂q from the kinematic tree's kernel, the public method from
        # Pinocchio's Coriolis matrices (tests/test_kinematic_tree.py): equal to rounding
        dM = robot.mass_matrix_derivatives(q)
        np.testing.assert_allclose(t.dM, dM, rtol=0, atol=1e-12 * np.abs(dM).max())
        np.testing.assert_allclose(t.grad_V, robot.potential_gradient(q), rtol=0, atol=0)
        np.testing.assert_array_equal(t.G0, robot.input_matrix(q))
        np.testing.assert_array_equal(t.D0, robot.damping_matrix(q))
        # each ∂M/∂qᵢ is symmetric
        np.testing.assert_allclose(
            t.dM, np.transpose(t.dM, (0, 2, 1)), atol=1e-14 * max(1, np.abs(t.dM).max())
        )
        # ∇V = RNEA(q, 0, 0) and V = -Σ mᵢ gᵀ cᵢ (Pinocchio, independently)
        np.testing.assert_allclose(
            t.grad_V, pin.rnea(robot.model, robot.model.createData(), q, 0 * q, 0 * q)
        )
        # (the bodies welded to the fixed base, inertias[0], only add a constant: left out)
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, q)
        expected_V = -sum(
            inertia.mass * float(robot.model.gravity.linear @ (data.oMi[i] * inertia.lever))
            for i, inertia in enumerate(robot.model.inertias)
            if i > 0
        )
        assert robot.potential(q) == pytest.approx(expected_V, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name", TESTED_ROBOTS)
def test_pinocchio_coriolis_and_forward_dynamics(get_model, sample_q, name):
    robot = get_model(name)
    rng = np.random.default_rng(len(name))
    data = robot.model.createData()
    h = 1e-6
    for q in sample_q(robot, name, k=2, salt=2):
        v = rng.uniform(-1, 1, robot.nv)
        tau = rng.uniform(-2, 2, robot.nv)
        C = robot.coriolis_matrix(q, v)
        # Ṁ along v by central differences = C + Cᵀ
        Mdot = (robot.mass_matrix(q + h * v) - robot.mass_matrix(q - h * v)) / (2 * h)
        np.testing.assert_allclose(C + C.T, Mdot, atol=1e-6 * max(1e-3, np.abs(Mdot).max()))
        # C v = RNEA(q, v, 0) - ∇V
        bias = pin.rnea(robot.model, data, q, v, 0 * v) - robot.potential_gradient(q)
        np.testing.assert_allclose(C @ v, bias, atol=1e-12 * max(1.0, np.abs(bias).max()))
        # the generic Christoffel C gives the same C v and Ṁ (C itself is not unique for n > 2)
        C_chr = RobotModel.coriolis_matrix(robot, q, v)
        np.testing.assert_allclose(C_chr @ v, bias, atol=1e-12 * max(1.0, np.abs(bias).max()))
        np.testing.assert_allclose(C_chr + C_chr.T, C + C.T, atol=1e-13 * max(1.0, np.abs(C).max()))
        # ABA = generic forward dynamics = M⁻¹(τ - C v - ∇V)
        acc = robot.forward_dynamics(q, v, tau)
        expected = np.linalg.solve(robot.mass_matrix(q), tau - bias - robot.potential_gradient(q))
        scale = max(1.0, np.abs(expected).max())
        np.testing.assert_allclose(acc, expected, atol=1e-9 * scale)
        np.testing.assert_allclose(
            RobotModel.forward_dynamics(robot, q, v, tau), expected, atol=1e-9 * scale
        )


def test_pinocchio_returned_matrices_are_copies():
    robot = load_robot("two_link_vertical", damping=[1.0, 2.0])
    q = np.zeros(2)
    robot.damping_matrix(q)[0, 0] = 99.0
    robot.input_matrix(q)[0, 1] = 99.0
    robot.mass_matrix(q)[0, 0] = 99.0
    np.testing.assert_array_equal(robot.damping_matrix(q), np.diag([1.0, 2.0]))
    np.testing.assert_array_equal(robot.input_matrix(q), np.eye(2))
    # M_r(0) = P⁻ᵀ M_θ(0) P⁻¹ = [[8, 2.5], [2.5, 1]]
    np.testing.assert_allclose(robot.mass_matrix(q), [[8.0, 2.5], [2.5, 1.0]], rtol=1e-14)


def test_joints_outside_limits(get_model):
    ur5 = get_model("ur5")
    q = np.zeros(6)
    assert ur5.joints_outside_limits(q) == []
    q[2] = 4.0  # elbow limit ±π
    assert ur5.joints_outside_limits(q) == ["elbow_joint"]
    kinova = get_model("kinova")
    q = np.array([100.0, 3.0, 3.0, -100.0, 3.0, 50.0])  # continuous joints 1, 4, 6 are unbounded
    assert kinova.joints_outside_limits(q) == []
    assert repr(ur5).startswith("PinocchioModel(nv=6") and "elbow_joint" in repr(ur5)


# ---- bad configurations to every model method --------------------------------------------
BAD_Q = {
    "too_long": [0.1, 0.2, 0.3],
    "too_short": [0.1],
    "nan": [np.nan, 0.0],
    "inf": [0.0, np.inf],
    "minus_inf": [-np.inf, 0.0],
    "matrix": [[0.1], [0.2]],
    "text": "ab",
}
METHODS = {
    "mass_matrix": lambda m, q: m.mass_matrix(q),
    "mass_matrix_derivatives": lambda m, q: m.mass_matrix_derivatives(q),
    "potential": lambda m, q: m.potential(q),
    "potential_gradient": lambda m, q: m.potential_gradient(q),
    "terms": lambda m, q: m.terms(q),
    "coriolis_matrix": lambda m, q: m.coriolis_matrix(q, np.zeros(2)),
    "forward_dynamics": lambda m, q: m.forward_dynamics(q, np.zeros(2), np.zeros(2)),
}


@pytest.mark.parametrize("model_name", ["paper_arm", "urdf_arm", "two_link_vertical"])
@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("bad", list(BAD_Q))
def test_bad_configuration_raises(get_model, model_name, method, bad):
    model = get_model(model_name)
    with pytest.raises(
        ConfigurationError,
        match=r"^q (must have shape \(2,\)|contains NaN or inf|must be a numeric)",
    ):
        METHODS[method](model, BAD_Q[bad])


@pytest.mark.parametrize("model_name", ["paper_arm", "urdf_arm", "two_link_vertical"])
@pytest.mark.parametrize("which", ["v", "tau"])
@pytest.mark.parametrize("bad", ["too_long", "nan", "inf"])
def test_bad_velocity_or_torque_raises(get_model, model_name, which, bad):
    model = get_model(model_name)
    q = np.array([0.1, 0.2])
    args = {"v": np.zeros(2), "tau": np.zeros(2), which: BAD_Q[bad]}
    with pytest.raises(
        ConfigurationError, match=rf"^{which} (must have shape|contains NaN or inf)"
    ) as info:
        model.forward_dynamics(q, args["v"], args["tau"])
    assert isinstance(info.value, IsstrackError)
    if which == "v":
        with pytest.raises(ConfigurationError, match=r"^v (must have shape|contains NaN or inf)"):
            model.coriolis_matrix(q, BAD_Q[bad])


def test_frame_position_rejects_bad_q(get_model):
    with pytest.raises(ConfigurationError, match="NaN or inf"):
        get_model("two_link_vertical").frame_position([np.nan, 0.0], "tool")


@pytest.mark.parametrize("th", thetas(7, 4))
@pytest.mark.parametrize("thd", [np.array([0.7, -1.3]), np.array([-2.0, 0.4])])
def test_closed_form_and_reparametrized_coriolis_match_christoffel(paper_arm, urdf_arm, th, thd):
    """PaperArm's closed-form eq (56), the URDF arm's PᵀC_r P (Pinocchio) and the generic
    Christoffel form agree, and satisfy Ṁ = C + Cᵀ (Ṁ by central differences along θ̇)."""
    christoffel = RobotModel.coriolis_matrix(paper_arm, th, thd)
    C_closed = paper_arm.coriolis_matrix(th, thd)
    C_pin = urdf_arm.coriolis_matrix(th, thd)
    np.testing.assert_allclose(C_closed, christoffel, atol=1e-14)
    np.testing.assert_allclose(C_pin, christoffel, atol=1e-13)
    np.testing.assert_allclose(C_pin, C_closed, atol=1e-13)
    h = 1e-6
    M_dot = (paper_arm.mass_matrix(th + h * thd) - paper_arm.mass_matrix(th - h * thd)) / (2 * h)
    np.testing.assert_allclose(C_closed + C_closed.T, M_dot, atol=1e-8)
    odd = PaperArm(**ODD)
    np.testing.assert_allclose(
        odd.coriolis_matrix(th, thd), RobotModel.coriolis_matrix(odd, th, thd), atol=1e-14
    )


# ---- joint kinds and units (issue 7) ---------------------------------------------------------
SLIDER_ARM = """<?xml version="1.0"?><robot name="slider_arm">
<link name="base"/>
<link name="carriage"><inertial><origin xyz="0 0 0"/><mass value="2.0"/>
<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
<link name="arm"><inertial><origin xyz="0.5 0 0"/><mass value="1.0"/>
<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
<joint name="lift" type="prismatic"><parent link="base"/><child link="carriage"/>
<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
<joint name="swing" type="revolute"><parent link="carriage"/><child link="arm"/>
<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
</robot>"""


def test_joint_kinds_of_a_prismatic_and_revolute_robot():
    from isstrack_pin.models import joint_units

    model = load_robot(SLIDER_ARM, gravity=9.81)
    assert model.joint_kinds == ("prismatic", "revolute")
    assert joint_units(model.joint_kinds) == (("m", "rad"), ("N", "N·m"))
    # the lift coordinate is a length: ∂V/∂z = (total mass)·g in N, and M_zz = total mass in kg
    q = np.array([0.3, 0.0])
    assert model.potential_gradient(q)[0] == pytest.approx(3.0 * 9.81, rel=1e-12)
    assert model.mass_matrix(q)[0, 0] == pytest.approx(3.0, rel=1e-12)
    assert reparametrize(model, np.diag([2.0, 1.0])).joint_kinds == ("prismatic", "revolute")


def test_joint_kinds_default_to_revolute():
    assert PaperArm().joint_kinds == ("revolute", "revolute")
    assert reparametrize(load_robot("two_link_vertical"), P).joint_kinds == ("revolute",) * 2
    with pytest.warns(IsstrackWarning, match="panda_finger_joint2 are kept as independent"):
        panda = load_robot("panda", default_locks=False)
    assert panda.joint_kinds == ("revolute",) * 7 + ("prismatic",) * 2
