"""Units: the singularity tests of M are relative, so a tiny but well-conditioned M is fine."""

from __future__ import annotations

import numpy as np
import pytest

from isstrack_pin import load_robot, momentum_geometry
from isstrack_pin.exceptions import SingularMassMatrixError
from isstrack_pin.geometry.momentum import geometry_from_terms
from isstrack_pin.models.base import ModelTerms


def _terms(M):
    n = M.shape[0]
    return ModelTerms(
        q=np.zeros(n),
        M=M,
        dM=np.zeros((n, n, n)),
        grad_V=np.zeros(n),
        G0=np.eye(n),
        D0=np.zeros((n, n)),
    )


def test_tiny_well_conditioned_mass_matrix_is_accepted():
    g = geometry_from_terms(_terms(1e-13 * np.eye(3)))
    np.testing.assert_allclose(g.T, np.eye(3) / np.sqrt(1e-13), rtol=1e-12)
    np.testing.assert_allclose(g.T @ g.T @ (1e-13 * np.eye(3)), np.eye(3), atol=1e-12)


def test_ill_conditioned_mass_matrix_is_rejected_whatever_its_scale():
    for scale in (1e-13, 1.0, 1e6):
        with pytest.raises(SingularMassMatrixError):
            geometry_from_terms(_terms(scale * np.diag([1.0, 1e-14])))


def _chain_urdf(mass: float) -> str:
    inertia = f'ixx="{mass}" iyy="{mass}" izz="{mass}" ixy="0" ixz="0" iyz="0"'
    links, joints, parent = ['<link name="base"/>'], [], "base"
    for i, axis in enumerate(("1 0 0", "0 1 0")):
        links.append(
            f'<link name="l{i}"><inertial><mass value="{mass}"/><inertia {inertia}/>'
            "</inertial></link>"
        )
        joints.append(
            f'<joint name="j{i}" type="prismatic"><parent link="{parent}"/><child link="l{i}"/>'
            f'<axis xyz="{axis}"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        )
        parent = f"l{i}"
    return f'<robot name="tiny">{"".join(links + joints)}</robot>'


def test_load_robot_accepts_tiny_masses_in_any_unit():
    robot = load_robot(_chain_urdf(1e-13), gravity=0.0)  # loading checks M at 5 configurations
    M = robot.mass_matrix(np.zeros(2))
    assert np.linalg.cond(M) < 10 and M.max() < 1e-12
    g = momentum_geometry(robot, np.zeros(2))
    np.testing.assert_allclose(g.T @ M @ g.T, np.eye(2), atol=1e-10)
