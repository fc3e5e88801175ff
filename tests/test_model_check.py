"""check_model: the library's M, ∇V and D₀ against MuJoCo's and PyBullet's models."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from isstrack_pin import IsstrackError, known_robots, load_robot
from isstrack_pin.exceptions import ConfigurationError, ModelError
from isstrack_pin.plants.agreement import QUANTITIES, check_plant, configurations
from isstrack_pin.plants.model_check import check_model
from isstrack_pin.plants.mujoco_plant import MujocoPlant, mujoco_urdf
from isstrack_pin.plants.pybullet_plant import PyBulletPlant

pytest.importorskip("mujoco")
pytest.importorskip("pybullet")

#: example robots whose URDF gives a moving link a physically impossible inertia (triangle
#: inequality or positive definiteness violated, or a massless moving body). Pinocchio takes
#: it; MuJoCo refuses to compile it; PyBullet silently zeroes that inertia.
INVALID_INERTIA = {
    "alex_psyonic_hands",
    "allegro_left_hand",
    "allegro_right_hand",
    "finger_edu",
    "human",
    "hyq",
    "icub_reduced",
    "pr2",
}


def loadable_robots() -> list:
    models = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name in known_robots():
            try:
                models.append(load_robot(name))
            except IsstrackError:  # e.g. SDF-only descriptions, icub's massless neck
                continue
    return models


def test_every_example_robot_agrees_with_both_engines():
    """The generated engine models equal the library's to rounding (MuJoCo) or to PyBullet's
    inertia diagonalisation (≈1e-9); the invalid-inertia files are refused or flagged."""
    models = loadable_robots()
    assert len(models) > 40
    checked = 0
    for model in models:
        name = model.info.source
        pb = check_model(model, "pybullet", n_random=1)
        if name in INVALID_INERTIA:
            with pytest.raises(ModelError, match=r"inertia|mass"):
                check_model(model, "mujoco", n_random=1)
            continue
        mj = check_model(model, "mujoco", n_random=1)
        # 1e-10, not 1e-12: where ∇V(q) nearly vanishes (solo8 at q = 0) the relative
        # rounding error grows (1.4e-12); the plant's default tolerance is 1e-8
        assert mj.passed(1e-10), (name, mj.summary())
        assert pb.passed(1e-8), (name, pb.summary())
        checked += 1
    assert checked >= 40


def test_pybullet_flags_what_mujoco_refuses():
    allegro = load_robot("allegro_left_hand", check_inertials=False)  # load_robot refuses it too
    assert check_model(allegro, "pybullet").errors["mass_matrix"] > 1e-2


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", damping=0.5)


def test_wrong_damping_is_reported_with_its_size(panda):
    plant = MujocoPlant(panda)
    plant.mj_model.dof_damping[plant._dofadr[2]] = 0.6  # one joint: 0.5 → 0.6
    report = check_plant(panda, plant)
    expected = 0.1 / np.sqrt(6 * 0.25 + 0.36)  # ‖ΔD‖_F / ‖D_engine‖_F
    assert report.errors["damping"] == pytest.approx(expected, rel=1e-12)
    assert report.errors["mass_matrix"] < 1e-12 and report.errors["gravity"] < 1e-12
    assert not report.passed()


def test_wrong_damping_in_pybullet(panda):
    urdf = re.sub(r'damping="[^"]*"', 'damping="0.0"', mujoco_urdf(panda))
    plant = PyBulletPlant(panda, urdf=urdf, check=False)
    assert check_plant(panda, plant).errors["damping"] == pytest.approx(1.0)
    plant.close()
    with pytest.raises(ModelError, match="damping"):
        PyBulletPlant(panda, urdf=urdf)


def test_a_dropped_link_inertia_is_caught_by_both_engines(panda):
    xml = mujoco_urdf(panda)
    start = xml.index('<link name="panda_link5"')
    block = xml[start : xml.index("</link>", start)]
    assert "<inertial>" in block
    broken = (
        xml[:start]
        + re.sub(r'<mass value="[^"]*"', '<mass value="1e-3"', block)
        + xml[start + len(block) :]
    )
    mj = check_plant(panda, MujocoPlant(panda, xml=broken, check=False))
    with PyBulletPlant(panda, urdf=broken, check=False) as plant:
        pb = check_plant(panda, plant)
    for report in (mj, pb):
        assert report.errors["mass_matrix"] > 1e-3
        assert report.errors["gravity"] > 1e-2
        assert report.errors["damping"] < 1e-12


def test_report_fields(panda):
    report = check_model(panda, "mujoco", n_random=3, seed=7)
    assert report.n_configurations == 5  # q = 0, the middle of the limits, 3 random
    assert set(report.errors) == set(QUANTITIES)
    d = report.to_dict()
    assert d["engine"] == "mujoco" and d["robot"] == "panda"
    qs = configurations(panda, 3, 7)
    assert qs[0].tolist() == [0.0] * 7
    np.testing.assert_array_equal(qs[1], panda.neutral())
    assert all(q in [c.tolist() for c in qs] for q in d["worst_q"].values())
    lo, hi = panda.position_limits
    assert all(np.all((q >= lo) & (q <= hi)) for q in qs[1:])


def test_bad_input(panda):
    with pytest.raises(ConfigurationError, match="engine"):
        check_model(panda, "bullet3")
    with pytest.raises(ConfigurationError, match="n_random"):
        check_model(panda, n_random=-1)
