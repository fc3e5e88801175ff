"""∂M/∂q and ∂∇V/∂q from one pass of forward kinematics (models/kinematic_tree.py and its
kernel) against Pinocchio: CRBA for M, C(q, e_k) + C(q, e_k)ᵀ for ∂M/∂q_k,
computeGeneralizedGravityDerivatives for ∂∇V/∂q, and central differences of CRBA and of the
generalised gravity."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import count_calls, random_chain, random_tree

from isstrack_pin import kernels as _kernels
from isstrack_pin.models.kinematic_tree import kinematic_tree
from isstrack_pin.models.pinocchio_model import LoadInfo, PinocchioModel
from isstrack_pin.models.robots import TESTED_ROBOTS

TOL = 1e-12


def _coriolis_dM(model: PinocchioModel, q: np.ndarray) -> np.ndarray:
    """Pinocchio's route, written out here: ∂M/∂q_k = C(q, e_k) + C(q, e_k)ᵀ."""
    out = []
    for k in range(model.nv):
        C = pin.computeCoriolisMatrix(model.model, model.data, q, np.eye(model.nv)[k]).copy()
        out.append(C + C.T)
    return np.array(out)


def _check(model: PinocchioModel, configurations) -> None:
    tree = model.tree
    assert tree is not None
    for q in configurations:
        M, dM, H = tree.mass_terms(np.asarray(q, dtype=np.float64))
        M_ref = pin.crba(model.model, model.data, q).copy()
        dM_ref = _coriolis_dM(model, q)
        H_ref = pin.computeGeneralizedGravityDerivatives(model.model, model.data, q).copy()
        np.testing.assert_allclose(M, M_ref, rtol=0, atol=TOL * np.abs(M_ref).max())
        np.testing.assert_allclose(dM, dM_ref, rtol=0, atol=TOL * np.abs(dM_ref).max())
        np.testing.assert_allclose(H, H_ref, rtol=0, atol=TOL * max(1.0, np.abs(H_ref).max()))
        # what the hot path hands the geometry and the sampled step is this ∂M/∂q, ∂∇V/∂q
        terms = model._terms(q)
        np.testing.assert_array_equal(terms.dM, dM)
        np.testing.assert_array_equal(terms.grad_V_jac, H)


@pytest.mark.parametrize("name", (*TESTED_ROBOTS, "two_link_vertical"))
def test_example_robots_match_crba_and_the_coriolis_matrices(name, get_model, sample_q):
    model = get_model(name)
    _check(model, sample_q(model, name, k=3))


@pytest.mark.parametrize("seed", range(4))
def test_random_trees_and_chains_match(seed):
    """Branches, prismatic and revolute joints, unaligned and axis-aligned axes."""
    rng = np.random.default_rng(seed)
    for model in (random_tree(seed, 9), random_chain(seed, 7)):
        _check(model, [rng.uniform(-2, 2, model.nv) for _ in range(2)])


@pytest.mark.parametrize("seed", range(3))
def test_rotated_derivatives_from_the_tree_state(seed):
    """Uᵀ(∂M/∂q_k)U from the tree's state (∂M/∂q_k = −(B_kᵀH_k + H_kᵀB_k), never formed)
    against Pinocchio's Coriolis route rotated by numpy, for any orthonormal U and weights
    1/(s_a + s_b), on branching trees with prismatic joints and on chains."""
    from isstrack_pin.kernels.kinematic_tree import rotated_mass_derivatives_to, tree_state_terms

    rng = np.random.default_rng(seed)
    for model in (random_tree(seed, 9), random_chain(seed, 7)):
        t, n = model.tree, model.nv
        q = rng.uniform(-2, 2, n)
        M, H, grad_V, S, Y, F = tree_state_terms(
            q, t.links, t.parents, t.prismatic, t.ancestor, t.gravity
        )
        for got, want in (
            (M, pin.crba(model.model, model.data, q)),
            (H, pin.computeGeneralizedGravityDerivatives(model.model, model.data, q)),
            (grad_V, pin.computeGeneralizedGravity(model.model, model.data, q)),
        ):
            np.testing.assert_allclose(got, want, rtol=0, atol=TOL * max(1.0, np.abs(want).max()))
        U = np.linalg.qr(rng.standard_normal((n, n)))[0]
        s = rng.uniform(0.5, 2.0, n)
        X = np.empty((n, n, n))
        rotated_mass_derivatives_to(X, S, Y, F, t.parents, U, s)
        want = U.T @ _coriolis_dM(model, q) @ U / (s[:, None] + s[None, :])
        np.testing.assert_allclose(X, want, rtol=0, atol=TOL * np.abs(want).max())
        assert np.array_equal(X, X.transpose(0, 2, 1))  # exactly symmetric, as (14)'s are


def test_branches_are_exercised():
    """The random trees really branch (so the 'other branch' zeros of the kernel are tested)."""
    parents = [list(random_tree(seed, 9).tree.parents) for seed in range(4)]
    assert all(len(set(p)) < len(p) for p in parents), parents


def test_central_differences_of_crba_and_gravity():
    """Independently of Pinocchio's derivatives: ∂M/∂q_k ≈ (M(q + εe_k) − M(q − εe_k)) / 2ε
    and the same for ∇V; ∂∇V/∂q is symmetric (a Hessian)."""
    model = random_tree(11, 8)
    q = np.random.default_rng(11).uniform(-1, 1, model.nv)
    _, dM, H = model.tree.mass_terms(q)
    eps = 1e-6
    for k in range(model.nv):
        e = np.zeros(model.nv)
        e[k] = eps
        fd = (model.mass_matrix(q + e) - model.mass_matrix(q - e)) / (2 * eps)
        np.testing.assert_allclose(dM[k], fd, rtol=0, atol=1e-7 * np.abs(dM).max())
        fd = (model.potential_gradient(q + e) - model.potential_gradient(q - e)) / (2 * eps)
        np.testing.assert_allclose(H[:, k], fd, rtol=0, atol=1e-7 * np.abs(H).max())
    np.testing.assert_allclose(H, H.T, rtol=0, atol=1e-13 * np.abs(H).max())


def test_the_hot_path_makes_no_coriolis_call(get_model, monkeypatch):
    """With the tree, _terms calls CRBA and gravity only; without the kernels (or without a
    tree) it falls back to the n Coriolis matrices, with the same result."""
    model = get_model("panda")
    q = model.neutral() + 0.1
    calls = count_calls(monkeypatch, pin, "computeCoriolisMatrix")
    fast = model._terms(q).dM
    assert calls == []
    monkeypatch.setattr(_kernels, "AVAILABLE", False)
    slow = model._terms(q).dM
    assert len(calls) == model.nv
    np.testing.assert_allclose(fast, slow, rtol=0, atol=TOL * np.abs(slow).max())


def test_joints_the_tree_does_not_describe_fall_back_to_pinocchio():
    """A spherical joint (nq = 4, nv = 3) or an unbounded revolute one (nq = 2): no tree, and
    the model's terms still come from Pinocchio's Coriolis matrices."""
    for joint in (pin.JointModelSpherical(), pin.JointModelRUBZ()):
        model = pin.Model()
        jid = model.addJoint(0, joint, pin.SE3.Identity(), "j")
        model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
        assert kinematic_tree(model) is None
    model = pin.Model()  # a 1-DOF revolute joint after a fixed offset: supported
    offset = pin.SE3(pin.utils.rpyToMatrix(0.3, -0.7, 1.1), np.array([0.1, -0.2, 0.3]))
    jid = model.addJoint(0, pin.JointModelRX(), offset, "j")
    inertia = pin.Inertia(1.3, np.array([0.05, 0.1, -0.2]), np.diag([0.02, 0.03, 0.04]))
    model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
    robot = PinocchioModel(model, np.zeros((1, 1)), np.eye(1), LoadInfo("one", None))
    assert robot.tree is not None
    robot_without = PinocchioModel(model, np.zeros((1, 1)), np.eye(1), LoadInfo("one", None))
    object.__setattr__(robot_without, "tree", None)
    q = np.array([0.4])
    # (1-DOF: ∂M/∂q = 0 exactly; both routes give it to rounding of M's size)
    scale = float(np.abs(robot._terms(q).M).max())
    np.testing.assert_allclose(
        robot_without._terms(q).dM, robot._terms(q).dM, rtol=0, atol=TOL * scale
    )


def test_a_change_of_coordinates_carries_the_hessian(get_model):
    """The paper's absolute angles (r = Pθ): the terms' ∂∇V/∂θ is Pᵀ(∂∇V/∂r)P, as
    Pinocchio's gravity derivatives give it."""
    model = get_model("urdf_arm")
    for q in (np.array([0.3, -1.2]), np.array([2.0, 0.4])):
        r = model.P @ q
        base = model.base
        H_r = pin.computeGeneralizedGravityDerivatives(base.model, base.data, r)
        want = model.P.T @ H_r @ model.P
        got = model._terms(q).grad_V_jac
        np.testing.assert_allclose(got, want, rtol=0, atol=TOL * np.abs(want).max())
        np.testing.assert_allclose(model.potential_hessian(q), want, atol=TOL * 50)


@pytest.mark.parametrize(
    "path", ["kuka_iiwa/model.urdf", "xarm/xarm6_with_gripper.urdf", "pendulum5.urdf"]
)
def test_third_party_urdfs_match(path, sample_q):
    """Robot files nobody here wrote (pybullet_data: a stiff iiwa, an xArm with mimic
    gripper joints locked by the loader, a 5-link pendulum)."""
    import pybullet_data  # in the `test` extra

    from isstrack_pin import load_robot
    from isstrack_pin.exceptions import DefaultLockWarning

    file = f"{pybullet_data.getDataPath()}/{path}"
    if "gripper" in path:  # the loader locks the gripper's joints, and says so
        with pytest.warns(DefaultLockWarning):  # its link3 breaks the triangle inequality
            model = load_robot(file, check_inertials=False)  # by 7 %: load it as written
    else:
        model = load_robot(file)
    _check(model, sample_q(model, path, k=2))
