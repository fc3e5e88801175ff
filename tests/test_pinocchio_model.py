"""PinocchioModel's fast paths and its place in the import graph."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pinocchio as pin

import isstrack_pin.models.pinocchio_model as pm


def test_pinocchio_model_does_not_import_the_loader():
    """loading.py imports pinocchio_model.py, never the other way round."""
    tree = ast.parse(Path(pm.__file__).read_text(encoding="utf-8"))
    imported = {
        node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
    } | {a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names}
    assert not any("loading" in name for name in imported), imported


def test_unchecked_terms_equal_the_checked_ones_and_the_coriolis_identity(get_model):
    """_terms (the hot path) gives what terms gives, with ∂M/∂q_k = C(q, e_k) + C(q, e_k)ᵀ."""
    robot = get_model("panda")
    q = robot.neutral() + np.linspace(-0.3, 0.3, robot.nv)
    a, b = robot.terms(q), robot._terms(q)
    for name in ("M", "dM", "grad_V", "G0", "D0", "G0_inv"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for k in range(robot.nv):
        C = pin.computeCoriolisMatrix(robot.model, robot.data, q, np.eye(robot.nv)[k])
        np.testing.assert_allclose(b.dM[k], C + C.T, atol=1e-14)
    v, tau = np.linspace(1, -1, robot.nv), np.linspace(-2, 2, robot.nv)
    np.testing.assert_array_equal(
        robot._forward_dynamics(q, v, tau), robot.forward_dynamics(q, v, tau)
    )


def test_subclasses_overriding_only_the_public_methods_are_used_without_recursion(get_model):
    """A user model that overrides ``terms``/``forward_dynamics`` through ``super()`` (e.g. to
    add a payload) is what the simulator's unchecked paths call, with no infinite loop."""
    from isstrack_pin.models import PaperArm

    class Heavier(PaperArm):
        def terms(self, q):
            t = super().terms(q)
            t.M = 2.0 * t.M
            t.dM = 2.0 * t.dM
            return t

        def forward_dynamics(self, q, v, tau):
            return 0.5 * super().forward_dynamics(q, v, tau)

    model, q = Heavier(), np.array([0.3, -0.2])
    np.testing.assert_allclose(model._terms(q).M, 2.0 * PaperArm().mass_matrix(q), rtol=1e-15)
    v, tau = np.array([0.1, 0.4]), np.array([1.0, -2.0])
    own = model.forward_dynamics(q, v, tau)  # its halving, on top of its doubled M
    np.testing.assert_array_equal(model._forward_dynamics(q, v, tau), own)
    t = model.terms(q)  # the generic Christoffel form with the doubled terms, by hand
    coriolis = np.einsum("k,kij,j->i", v, t.dM, v) - 0.5 * np.einsum("i,kij,j->k", v, t.dM, v)
    expected = 0.5 * np.linalg.solve(t.M, tau - coriolis - t.grad_V)
    np.testing.assert_allclose(own, expected, rtol=1e-13)
