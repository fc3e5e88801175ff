"""MJCF robots: load_robot("model.xml") through Pinocchio's MJCF parser."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from isstrack_pin import ModelError, UnsupportedJointError, URDFError, load_robot
from isstrack_pin.models.mjcf import MJCFError, is_mjcf

DATA = Path(__file__).parent / "data"
TWO_LINK = DATA / "two_link_vertical.xml"


def configurations(n: int, k: int = 6) -> list[np.ndarray]:
    rng = np.random.default_rng(11)
    return [np.zeros(n)] + [rng.uniform(-np.pi, np.pi, n) for _ in range(k)]


def test_two_link_mjcf_equals_the_urdf_arm(get_model):
    mjcf = load_robot(TWO_LINK)
    urdf = get_model("two_link_vertical")
    assert mjcf.joint_names == urdf.joint_names
    assert mjcf.info.mjcf_path == str(TWO_LINK.resolve()) and mjcf.info.urdf_xml == ""
    for q in configurations(2):
        np.testing.assert_allclose(mjcf.mass_matrix(q), urdf.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(
            mjcf.potential_gradient(q), urdf.potential_gradient(q), atol=1e-12
        )
        np.testing.assert_allclose(
            mjcf.mass_matrix_derivatives(q), urdf.mass_matrix_derivatives(q), atol=1e-12
        )
        np.testing.assert_allclose(mjcf.damping_matrix(q), urdf.damping_matrix(q), atol=1e-12)
    np.testing.assert_allclose(mjcf.model.gravity.linear, [0, 0, -9.81])
    # closed form: M11(q2 = 0) = J1 + J2 + m1 (l/2)² + m2 (l + l/2)² = 8 kg m²
    assert mjcf.mass_matrix([0.0, 0.0])[0, 0] == pytest.approx(0.5 + 3 * 0.25 + 3 * 2.25)


def write(tmp_path: Path, text: str, name: str = "robot.xml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def variant(tmp_path: Path, old: str, new: str, count: int = 0) -> Path:
    text = TWO_LINK.read_text(encoding="utf-8")
    assert old in text
    return write(tmp_path, text.replace(old, new, count or -1))


def test_armature_is_on_the_diagonal_of_M_in_the_model_and_its_plant(tmp_path, get_model):
    """Decision: armature stays in pin's model.armature, which CRBA and ABA add to M's
    diagonal; MuJoCo's mj_fullM does the same."""
    path = variant(tmp_path, '<joint damping="1.0"/>', '<joint damping="1.0" armature="0.3"/>')
    arm = load_robot(path)
    urdf = get_model("two_link_vertical")
    q = np.array([0.4, -1.1])
    np.testing.assert_allclose(arm.mass_matrix(q), urdf.mass_matrix(q) + 0.3 * np.eye(2))
    tau = np.array([1.0, -2.0])
    qdd = arm.forward_dynamics(q, np.zeros(2), tau)
    np.testing.assert_allclose(
        qdd, np.linalg.solve(arm.mass_matrix(q), tau - arm.potential_gradient(q)), atol=1e-12
    )
    pytest.importorskip("mujoco")
    from isstrack_pin.model_check import check_model

    assert check_model(arm, "mujoco").passed(1e-12)


def test_degrees_locks_and_file_gravity(tmp_path):
    text = TWO_LINK.read_text(encoding="utf-8")
    text = text.replace('angle="radian"', 'angle="degree"')
    text = text.replace('range="-3.141592653589793 3.141592653589793"', 'range="-90 45"')
    text = text.replace('gravity="0 0 -9.81"', 'gravity="0 0 -3.7"')
    model = load_robot(write(tmp_path, text))
    np.testing.assert_allclose(model.position_limits[0], np.radians([-90, -90]))
    np.testing.assert_allclose(model.position_limits[1], np.radians([45, 45]))
    assert model.gravity == pytest.approx(3.7)
    assert load_robot(write(tmp_path, text), gravity=9.81).gravity == pytest.approx(9.81)
    locked = load_robot(write(tmp_path, text), locked_joints=("joint2",))
    assert locked.joint_names == ("joint1",)
    # link 2 welded straight: M = J1 + J2 + m1 (l/2)² + m2 (3l/2)² = 8 kg m², no q-dependence
    assert locked.mass_matrix([0.7])[0, 0] == pytest.approx(8.0)


@pytest.mark.parametrize(
    ("old", "new", "error", "match"),
    [
        ('<body name="link1" pos="0 0 0">', '<body name="link1" pos="0 0 0"><freejoint/>',
         UnsupportedJointError, "free joint"),
        ('type="hinge"', 'type="ball"', UnsupportedJointError, "ball"),
        ('<joint damping="1.0"/>', '<joint damping="1.0" stiffness="5"/>', MJCFError, "spring"),
        ('name="joint2" type="hinge"', 'name="joint2" ref="0.2" type="hinge"', MJCFError, "ref"),
        ("</worldbody>", '</worldbody><equality><joint joint1="joint1" joint2="joint2"/>'
         "</equality>", MJCFError, "equality"),
        ("</mujoco>", "", MJCFError, "malformed"),
        ('gravity="0 0 -9.81"', 'gravity="0 -9.81"', MJCFError, "gravity"),
    ],
)  # fmt: skip
def test_unsupported_features_are_clear_errors(tmp_path, old, new, error, match):
    with pytest.raises(error, match=match):
        load_robot(variant(tmp_path, old, new, count=1))


def test_warnings_and_other_errors(tmp_path):
    with pytest.warns(UserWarning, match="frictionloss"):
        load_robot(variant(tmp_path, '<joint damping="1.0"/>', '<joint frictionloss="0.1"/>'))
    extra = '<body name="ball" pos="2 0 0"><freejoint/><geom size="0.1"/></body></worldbody>'
    with pytest.warns(UserWarning, match="ball"):  # a free-standing body is not the robot
        model = load_robot(variant(tmp_path, "</worldbody>", extra))
    assert model.nv == 2
    with pytest.raises(URDFError, match="file path"):
        load_robot(TWO_LINK.read_text(encoding="utf-8"))
    with pytest.raises(ModelError, match="no such joint"):
        load_robot(TWO_LINK, locked_joints=("elbow",))
    assert is_mjcf('<?xml version="1.0"?>\n<!-- c -->\n<mujoco model="x"/>')
    assert not is_mjcf("<robot name='x'/>")


def test_visual_model_of_an_mjcf_robot():
    geom = load_robot(TWO_LINK).build_visual_model()
    assert geom.ngeoms == 2


def pybullet_mjcf(name: str) -> Path:
    pybullet_data = pytest.importorskip("pybullet_data")
    return Path(pybullet_data.getDataPath()) / "mjcf" / name


def test_a_registry_mjcf_arm_agrees_with_mujoco():
    """pybullet_data's pusher.xml (7-DOF arm, inertia from capsule geoms of density 300,
    armature 0.04 from <default>, object/target bodies beside it): Pinocchio's parse equals
    MuJoCo's compile, with gravity switched on."""
    pytest.importorskip("mujoco")
    from isstrack_pin.model_check import check_model

    with pytest.warns(UserWarning, match="ignored"):
        arm = load_robot(pybullet_mjcf("pusher.xml"), gravity=9.81)
    assert arm.nv == 7
    np.testing.assert_array_equal(arm.model.armature, 0.04)
    report = check_model(arm, "mujoco")
    assert report.passed(1e-12), report.summary()
    # the geoms have mass: M is not just the armature
    assert np.linalg.norm(arm.mass_matrix(np.zeros(7)) - 0.04 * np.eye(7)) > 0.1


def test_the_check_catches_a_parse_disagreement():
    """thrower.xml: Pinocchio's and MuJoCo's gravity torque of the tiny-mass fingers differ;
    the agreement check reports it instead of letting the two models silently differ."""
    pytest.importorskip("mujoco")
    from isstrack_pin.model_check import check_model

    with pytest.warns(UserWarning):
        arm = load_robot(pybullet_mjcf("thrower.xml"), gravity=9.81)
    assert not check_model(arm, "mujoco").passed(1e-8)


def test_engine_plants_of_mjcf_robots():
    pytest.importorskip("mujoco")
    from isstrack_pin import ConfigurationError
    from isstrack_pin.plants.mujoco_plant import MujocoPlant
    from isstrack_pin.plants.pybullet_plant import PyBulletPlant

    model = load_robot(TWO_LINK, locked_joints=("joint2",))
    plant = MujocoPlant(model)
    assert plant.mj_model.nv == 1 and plant.check_report.passed(1e-12)
    with pytest.raises(ConfigurationError, match="MJCF"):
        PyBulletPlant(model)
