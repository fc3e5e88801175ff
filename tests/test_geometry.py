"""momentum_geometry: T = M^{-1/2}, ∂T⁻¹/∂q (Lyapunov eq 14), A, S, S̄ (section 3.1, Remark 1)."""

from __future__ import annotations

import numpy as np
import pytest

from isstrack_pin import RobotModel, momentum_geometry
from isstrack_pin.exceptions import ConfigurationError, SingularMassMatrixError
from isstrack_pin.geometry.momentum import MomentumGeometry
from isstrack_pin.models import PaperArm
from isstrack_pin.models.robots import TESTED_ROBOTS

MODELS = (*TESTED_ROBOTS, "two_link_vertical", "paper_arm", "urdf_arm")
H = 1e-6  # central-difference step
FD_RTOL = 1e-6  # relative to the largest entry of the derivative; central FD error is ~1e-9 here


@pytest.fixture(params=MODELS)
def case(request, get_model, sample_q):
    """(name, model, [(q, geometry), ...]) at three seeded random configurations."""
    name = request.param
    model = get_model(name)
    return (
        name,
        model,
        [(q, momentum_geometry(model, q)) for q in sample_q(model, name, k=3, salt=7)],
    )


def fd(f, q):
    """Central differences of f at q, stacked: [i] = ∂f/∂qᵢ."""
    E = np.eye(len(q))
    return np.array([(f(q + H * e) - f(q - H * e)) / (2 * H) for e in E])


def test_T_is_inverse_square_root(case):
    _, model, samples = case
    n = model.nv
    for q, g in samples:
        assert isinstance(g, MomentumGeometry) and g.n == n
        M = g.terms.M
        np.testing.assert_array_equal(g.q, q)
        np.testing.assert_allclose(g.T @ g.T @ M, np.eye(n), atol=1e-12)
        np.testing.assert_allclose(g.T, g.T.T, atol=1e-15 * np.abs(g.T).max())
        np.testing.assert_allclose(g.T_inv @ g.T_inv, M, atol=1e-13 * np.abs(M).max())
        np.testing.assert_allclose(g.T_inv @ g.T, np.eye(n), atol=1e-12)
        assert np.linalg.eigvalsh(g.T)[0] > 0  # the positive-definite root
        np.testing.assert_allclose(g.eigenvalues, np.linalg.eigvalsh(M), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(g.D, g.T @ g.terms.D0 @ g.T, rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(g.G, g.T @ g.terms.G0, rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(g.G_inv() @ g.G, np.eye(n), atol=1e-12)
        np.testing.assert_array_equal(g.grad_V, g.terms.grad_V)
        # kinetic energy ½|p|² with p = T p0 equals ½ p0ᵀ M⁻¹ p0 (eq 10, 11)
        p0 = np.linspace(-1.0, 2.0, n)
        assert 0.5 * np.sum((g.T @ p0) ** 2) == pytest.approx(
            0.5 * p0 @ np.linalg.solve(M, p0), rel=1e-11
        )


def test_lyapunov_residual(case):
    """dT_inv[i] solves eq (14): ∂M/∂qᵢ = X T⁻¹ + T⁻¹ X, and is symmetric."""
    _, model, samples = case
    for _, g in samples:
        scale = max(np.abs(g.terms.dM).max(), 1e-300)
        for i in range(model.nv):
            X = g.dT_inv[i]
            residual = g.terms.dM[i] - (X @ g.T_inv + g.T_inv @ X)
            assert np.abs(residual).max() <= 1e-12 * scale, (i, np.abs(residual).max())
            np.testing.assert_allclose(X, X.T, atol=1e-14 * scale)


def test_dT_inv_against_finite_differences(case):
    _, model, samples = case
    for q, g in samples:
        expected = fd(lambda x: momentum_geometry(model, x).T_inv, q)
        np.testing.assert_allclose(
            g.dT_inv, expected, rtol=0, atol=FD_RTOL * np.abs(g.dT_inv).max()
        )


def test_dM_against_finite_differences(case):
    _, model, samples = case
    for q, g in samples:
        expected = fd(model.mass_matrix, q)
        np.testing.assert_allclose(
            g.terms.dM, expected, rtol=0, atol=FD_RTOL * np.abs(g.terms.dM).max()
        )


def test_grad_V_against_finite_differences(case):
    _, model, samples = case
    for q, g in samples:
        expected = fd(model.potential, q)
        np.testing.assert_allclose(
            g.grad_V, expected, rtol=0, atol=FD_RTOL * np.abs(g.grad_V).max()
        )


def test_S_skew_and_linear(case):
    name, model, samples = case
    rng = np.random.default_rng(len(name))
    for _, g in samples:
        p1, p2 = rng.standard_normal((2, model.nv))
        a, b = 1.7, -0.6
        S1 = g.S(p1)
        scale = np.abs(S1).max()
        assert scale > 0
        np.testing.assert_allclose(S1 + S1.T, 0.0, atol=1e-13 * scale)
        np.testing.assert_allclose(g.S(a * p1 + b * p2), a * S1 + b * g.S(p2), atol=1e-13 * scale)
        # eq (17): S(q, p) = Σ S(q, eᵢ) pᵢ
        np.testing.assert_allclose(
            S1,
            sum(g.S(e) * pi for e, pi in zip(np.eye(model.nv), p1, strict=True)),
            atol=1e-13 * scale,
        )


def test_S_bar_identity(case):
    """Eq (13): S̄(q, a) b = S(q, b) a; eq (18): column j of S̄(q, p) is S(q, eⱼ) p."""
    name, model, samples = case
    rng = np.random.default_rng(len(name) + 100)
    for _, g in samples:
        a, b = rng.standard_normal((2, model.nv))
        lhs, rhs = g.S_bar(a) @ b, g.S(b) @ a
        np.testing.assert_allclose(lhs, rhs, atol=1e-12 * np.abs(rhs).max())
        columns = np.column_stack([g.S(e) @ a for e in np.eye(model.nv)])
        np.testing.assert_allclose(g.S_bar(a), columns, atol=1e-12 * np.abs(columns).max())
        if model.nv > 1:  # S̄ is in general not skew-symmetric
            Sb = g.S_bar(a)
            assert np.abs(Sb + Sb.T).max() > 1e-6 * np.abs(Sb).max()


def test_S_against_definition_12(case):
    """S(q, p) = T [Jᵀ - J] T with J = ∂(T⁻¹(q) p)/∂q by central differences."""
    name, model, samples = case
    rng = np.random.default_rng(len(name) + 200)
    for q, g in samples:
        p = rng.standard_normal(model.nv)
        J = fd(lambda x, p=p: momentum_geometry(model, x).T_inv @ p, q).T  # J[:, i] = ∂(T⁻¹p)/∂qᵢ
        expected = g.T @ (J.T - J) @ g.T
        # FD error in J (≤ FD_RTOL·max|A|) is amplified by at most ‖T‖₂² in T (·) T
        tol = FD_RTOL * np.abs(g.A(p)).max() * np.linalg.norm(g.T, 2) ** 2
        assert tol < 0.01 * np.abs(expected).max()  # the comparison is meaningful
        np.testing.assert_allclose(g.S(p), expected, rtol=0, atol=tol)


def test_A_and_N(case):
    """A(p) column i = (∂T⁻¹/∂qᵢ) p (eq 15); N(w) = Σ wᵢ ∂T⁻¹/∂qᵢ is symmetric, N(w) p = A(p) w."""
    name, model, samples = case
    rng = np.random.default_rng(len(name) + 300)
    for _, g in samples:
        p, w = rng.standard_normal((2, model.nv))
        A = g.A(p)
        assert A.shape == (model.nv, model.nv)
        for i in range(model.nv):
            np.testing.assert_allclose(A[:, i], g.dT_inv[i] @ p, rtol=1e-14, atol=1e-15)
        N = g.N(w)
        np.testing.assert_allclose(
            N, sum(wi * X for wi, X in zip(w, g.dT_inv, strict=True)), atol=1e-14
        )
        np.testing.assert_allclose(N, N.T, atol=1e-14 * max(1.0, np.abs(N).max()))
        np.testing.assert_allclose(N @ p, A @ w, atol=1e-13 * max(1.0, np.abs(A @ w).max()))


def test_transformed_dynamics_eq11(case):
    """Along the plant (1) with u = 0, D0 = 0, δ = 0: ṗ = d(T p0)/dt = -T∇V + S(q, p) p (eq 11)."""
    name, model, samples = case
    rng = np.random.default_rng(len(name) + 400)
    for q, g in samples:
        qdot = rng.standard_normal(model.nv)  # velocities of order 1, p0 = M q̇
        p0 = g.terms.M @ qdot
        # ṗ0 = -∇_q H0 = ½ [qdotᵀ ∂M/∂qᵢ qdot]ᵢ - ∇V
        p0dot = 0.5 * np.einsum("j,ijk,k->i", qdot, g.terms.dM, qdot) - g.grad_V
        T_plus = momentum_geometry(model, q + H * qdot).T
        T_minus = momentum_geometry(model, q - H * qdot).T
        pdot = (T_plus - T_minus) / (2 * H) @ p0 + g.T @ p0dot
        p = g.T @ p0
        predicted = -g.T @ g.grad_V + g.S(p) @ p
        np.testing.assert_allclose(predicted, pdot, atol=1e-6 * max(1.0, np.abs(pdot).max()))


# ---- the paper's arm: a few numbers --------------------------------------------------------
def test_paper_arm_initial_geometry():
    """At q(0) = 0 (section 5.1): M = [[4, 1.5], [1.5, 1]], ∂M/∂q = 0, so ∂T⁻¹/∂q = 0 and S = 0."""
    g = momentum_geometry(PaperArm(), [0.0, 0.0])
    np.testing.assert_allclose(g.T @ g.T, np.linalg.inv([[4.0, 1.5], [1.5, 1.0]]), atol=1e-15)
    np.testing.assert_array_equal(g.dT_inv, np.zeros((2, 2, 2)))
    np.testing.assert_array_equal(g.S([-1.0, 2.0]), np.zeros((2, 2)))
    lam = np.linalg.eigvalsh([[4.0, 1.5], [1.5, 1.0]])
    np.testing.assert_allclose(g.eigenvalues, lam, rtol=1e-15)
    np.testing.assert_allclose(np.linalg.eigvalsh(g.T_inv), np.sqrt(lam), rtol=1e-14)


# ---- bad input ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["two_link_vertical", "paper_arm", "urdf_arm", "panda"])
@pytest.mark.parametrize(
    "bad, fragment",
    [
        ("short", r"q must have shape"),
        ("long", r"q must have shape"),
        ("nan", r"q contains NaN or inf"),
        ("inf", r"q contains NaN or inf"),
        ("text", r"q must be a numeric vector"),
    ],
)
def test_momentum_geometry_bad_q(get_model, name, bad, fragment):
    model = get_model(name)
    n = model.nv
    q = {
        "short": np.zeros(n - 1),
        "long": np.zeros(n + 1),
        "nan": np.r_[np.zeros(n - 1), np.nan],
        "inf": np.r_[-np.inf, np.zeros(n - 1)],
        "text": "not a vector",
    }[bad]
    with pytest.raises(ConfigurationError, match=fragment):
        momentum_geometry(model, q)


class _Degenerate(RobotModel):
    """M(q) = diag(1, q₁²): singular at q₁ = 0; NaN at q₁ = 7 (a broken model)."""

    nv = 2
    joint_names = ("a", "b")

    def mass_matrix(self, q):
        q = self.check_configuration(q)
        return np.diag([1.0, np.nan if q[0] == 7.0 else q[0] ** 2])

    def mass_matrix_derivatives(self, q):
        q = self.check_configuration(q)
        dM = np.zeros((2, 2, 2))
        dM[0, 1, 1] = 2 * q[0]
        return dM

    def potential(self, q):
        return 0.0

    def potential_gradient(self, q):
        return np.zeros(2)


@pytest.mark.parametrize("q1", [0.0, 7.0])
def test_singular_or_broken_mass_matrix(q1):
    with pytest.raises(
        SingularMassMatrixError, match=r"M\(q\) is not positive definite at q = .*eq \(2\)"
    ):
        momentum_geometry(_Degenerate(), [q1, 0.0])
    g = momentum_geometry(_Degenerate(), [0.5, 0.0])  # regular elsewhere
    np.testing.assert_allclose(g.T, np.diag([1.0, 2.0]), rtol=1e-15)
    np.testing.assert_allclose(g.dT_inv[0], np.diag([0.0, 1.0]), rtol=1e-15)  # ∂|q₁|/∂q₁ = 1
