"""PyBulletPlant: the same robot in PyBullet, against the library's semi-implicit Euler plant."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from isstrack_pin import load_robot
from isstrack_pin.exceptions import ConfigurationError, MissingExtraError
from isstrack_pin.plants import ModelPlant
from isstrack_pin.plants.pybullet_plant import PyBulletPlant

pytest.importorskip("pybullet")


def test_pybullet_is_semi_implicit_euler_of_the_same_model():
    """PyBullet integrates v ← v + h q̈, q ← q + h v with explicit joint damping: with the
    same held inputs it follows ModelPlant("semi-implicit-euler") to PyBullet's own
    rounding, and differs from the RK4 plant at first order."""
    model = load_robot(
        "panda", damping=np.linspace(0.1, 0.7, 7), input_matrix=np.diag(np.linspace(0.8, 1.4, 7))
    )
    rng = np.random.default_rng(5)
    u_seq = rng.normal(scale=2.0, size=(300, 7))
    delta = rng.normal(size=7)
    q0, v0 = model.neutral() + 0.3, rng.normal(size=7)
    out = {}
    for key, plant in {
        "pb": PyBulletPlant(model, substeps=2),
        "sie": ModelPlant(model, "semi-implicit-euler", 2),
        "rk4": ModelPlant(model, "rk4", 4),
    }.items():
        with plant:
            plant.reset(q0, v0)
            for u in u_seq:
                plant.step(u, 1e-3, delta)
            out[key] = (plant.q, plant.v)
    assert np.abs(out["sie"][0] - q0).max() > 0.05
    np.testing.assert_allclose(out["pb"][0], out["sie"][0], atol=1e-8)
    np.testing.assert_allclose(out["pb"][1], out["sie"][1], atol=1e-6)
    assert np.abs(out["pb"][0] - out["rk4"][0]).max() > 1e-5


def test_massless_links_stay_massless():
    """two_link_vertical's tool link has no <inertial>; PyBullet's default would be 1 kg."""
    model = load_robot("two_link_vertical")
    with PyBulletPlant(model) as plant:
        assert plant.check_report.worst < 1e-12


def test_bad_input(monkeypatch):
    model = load_robot("two_link_vertical")
    with pytest.raises(ConfigurationError, match="substeps"):
        PyBulletPlant(model, substeps=1.5)
    monkeypatch.setitem(sys.modules, "pybullet", None)
    with pytest.raises(MissingExtraError, match=r"isstrack_pin\[pybullet\]"):
        PyBulletPlant(model)
