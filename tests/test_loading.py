"""load_robot: example robots, options (gravity, damping, input matrix, locking) and bad input."""

from __future__ import annotations

import warnings
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest

from isstrack_pin import IsstrackError, IsstrackWarning, known_robots, load_robot
from isstrack_pin.exceptions import (
    ConfigurationError,
    ModelError,
    RobotNotFoundError,
    SingularMassMatrixError,
    UnsupportedJointError,
    URDFError,
)
from isstrack_pin.models import PinocchioModel
from isstrack_pin.models.robots import TESTED_ROBOTS

REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}

# ---- small URDFs written for the tests ---------------------------------------------------
LIMIT = '<limit lower="-3" upper="3" effort="10" velocity="10"/>'


def link(name: str, mass: float | None = 1.0) -> str:
    if mass is None:
        return f'<link name="{name}"/>'
    ixx, iyy = 0.01 * mass, 0.1 * mass
    return (
        f'<link name="{name}"><inertial><origin xyz="0.5 0 0"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{iyy}"/>'
        "</inertial></link>"
    )


def joint(
    name: str, kind: str, parent: str, child: str, extra: str = LIMIT, axis: str = "0 0 1"
) -> str:
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0 0"/><axis xyz="{axis}"/>{extra}</joint>'
    )


def robot(*parts: str, name: str = "test") -> str:
    return f'<?xml version="1.0"?><robot name="{name}">{"".join(parts)}</robot>'


ONE_LINK = robot(link("base", None), link("a"), joint("j1", "revolute", "base", "a", axis="0 1 0"))


# ---- example robots ----------------------------------------------------------------------
def test_known_robots_lists_the_tested_ones():
    names = known_robots()
    assert "two_link_vertical" in names
    assert set(TESTED_ROBOTS) <= set(names)


@pytest.mark.parametrize(
    "name, nv",
    [
        ("ur5", 6),
        ("ur10", 6),
        ("panda", 7),
        ("xarm7", 7),
        ("z1", 6),
        ("talos_arm", 6),
        ("kinova", 6),
        ("double_pendulum", 2),
        ("so100", 5),
        ("two_link_vertical", 2),
    ],
)
def test_example_robot_dimensions(get_model, name, nv):
    r = get_model(name)
    assert isinstance(r, PinocchioModel)
    assert r.nv == nv
    assert r.model.nq == r.model.nv == nv
    assert len(r.joint_names) == nv
    # fixed base: every remaining joint is a one-DOF revolute or prismatic joint
    for j in list(r.model.joints)[1:]:
        assert j.nq == 1 and j.nv == 1
        assert j.shortname() in REVOLUTE | {"JointModelPX", "JointModelPY", "JointModelPZ"}


def test_panda_locks_its_fingers_by_default(get_model):
    panda = get_model("panda")
    assert panda.nv == 7
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert panda.info.locked_joints == ("panda_finger_joint1", "panda_finger_joint2")
    with pytest.warns(IsstrackWarning, match="panda_finger_joint2 are kept as independent"):
        full = load_robot("panda", default_locks=False)
    assert full.nv == 9
    assert "panda_finger_joint1" in full.joint_names and full.info.locked_joints == ()
    # the arm's mass matrix is the full one with the fingers held at 0 (rows/columns dropped)
    q = np.array([0.1, -0.4, 0.3, -2.0, 0.2, 1.5, 0.7])
    M_full = full.mass_matrix(np.concatenate([q, [0.0, 0.0]]))
    np.testing.assert_allclose(panda.mass_matrix(q), M_full[:7, :7], rtol=1e-12, atol=1e-14)


def test_kinova_continuous_joints_become_unbounded(get_model):
    kinova = get_model("kinova")
    assert kinova.nv == 6 and kinova.model.nq == 6  # Pinocchio's continuous joints have nq = 2
    converted = ("j2s6s200_joint_1", "j2s6s200_joint_4", "j2s6s200_joint_6")
    assert kinova.info.converted_joints == converted
    lo, hi = kinova.position_limits
    for i, name in enumerate(kinova.joint_names):
        if name in converted:
            assert lo[i] == -np.inf and hi[i] == np.inf
        else:
            assert np.isfinite(lo[i]) and np.isfinite(hi[i]) and lo[i] < hi[i]
    assert [j.shortname() for j in list(kinova.model.joints)[1:]] == ["JointModelRZ"] * 6


def test_so100_is_fixed_base(get_model):
    so100 = get_model("so100")
    assert so100.model.nq == so100.model.nv == so100.nv == 5
    assert so100.model.njoints == 6  # universe + 5 arm joints, no free-flyer
    assert so100.model.joints[1].shortname() in REVOLUTE
    assert "FreeFlyer" not in "".join(j.shortname() for j in so100.model.joints)
    assert so100.joint_names[0] == "shoulder_pan"
    assert so100.info.locked_joints == ("gripper",)
    assert "gripper" not in so100.joint_names


def test_default_gripper_locking(get_model):
    assert get_model("z1").info.locked_joints == ("jointGripper",)
    assert "jointGripper" not in get_model("z1").joint_names
    assert get_model("talos_arm").info.locked_joints == ("gripper_left_joint",)
    assert get_model("ur5").info.locked_joints == ()
    # so100 with its gripper kept (its link was named like the joint: renamed, still lockable)
    so100_full = load_robot("so100", default_locks=False)
    assert so100_full.nv == 6 and so100_full.joint_names[-1] == "gripper"


def test_locked_joints_by_name(get_model):
    full = load_robot("ur5", default_locks=False)
    reduced = load_robot("ur5", locked_joints=("elbow_joint", "wrist_3_joint"))
    assert reduced.nv == 4
    keep = [0, 1, 3, 4]
    assert reduced.joint_names == tuple(full.joint_names[i] for i in keep)
    assert reduced.info.locked_joints == ("elbow_joint", "wrist_3_joint")
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = rng.uniform(-2, 2, 4)
        q_full = np.zeros(6)
        q_full[keep] = q
        M_expected = full.mass_matrix(q_full)[np.ix_(keep, keep)]
        np.testing.assert_allclose(reduced.mass_matrix(q), M_expected, rtol=1e-12, atol=1e-14)
        g_expected = full.potential_gradient(q_full)[keep]  # entry 0 is 0 up to rounding
        np.testing.assert_allclose(
            reduced.potential_gradient(q), g_expected, atol=1e-13 * np.abs(g_expected).max()
        )
    np.testing.assert_array_equal(reduced.position_limits[1], full.position_limits[1][keep])
    # the default model of ur5 is the full one
    np.testing.assert_array_equal(
        get_model("ur5").mass_matrix(np.ones(6)), full.mass_matrix(np.ones(6))
    )


# ---- sources: name, path, Path, XML string -----------------------------------------------
def test_sources_are_equivalent(get_model, tmp_path):
    by_name = get_model("two_link_vertical")
    path = by_name.info.urdf_path
    assert path is not None and Path(path).name == "two_link_vertical.urdf"
    xml = Path(path).read_text(encoding="utf-8")
    copy = tmp_path / "arm.urdf"
    copy.write_text(xml, encoding="utf-8")
    q = np.array([0.3, -0.8])
    for other in (load_robot(path), load_robot(Path(path)), load_robot(xml), load_robot(str(copy))):
        np.testing.assert_allclose(other.mass_matrix(q), by_name.mass_matrix(q), rtol=1e-15)
        np.testing.assert_allclose(
            other.potential_gradient(q), by_name.potential_gradient(q), rtol=1e-15
        )
        assert other.joint_names == ("joint1", "joint2")
    assert load_robot(xml).info.source == "<xml string>"
    assert load_robot(xml).info.urdf_path is None
    assert load_robot(str(copy)).info.package_dirs == (str(tmp_path.resolve()),)


def test_prismatic_and_continuous_joints():
    """Vertical prismatic joint moving 2 kg: M = [[2]], ∇V = [2g]; a continuous joint: unbounded."""
    slider = robot(
        link("base", None), link("a", 2.0), joint("lift", "prismatic", "base", "a", axis="0 0 1")
    )
    r = load_robot(slider)
    np.testing.assert_allclose(r.mass_matrix([0.4]), [[2.0]], rtol=1e-15)
    np.testing.assert_allclose(r.potential_gradient([0.4]), [2.0 * 9.81], rtol=1e-15)
    assert r.potential([0.4]) == pytest.approx(2.0 * 9.81 * 0.4, rel=1e-14)
    spinner = robot(
        link("base", None), link("a"), joint("spin", "continuous", "base", "a", extra="")
    )
    r = load_robot(spinner)
    assert r.info.converted_joints == ("spin",) and r.model.nq == 1
    assert r.position_limits[0][0] == -np.inf and r.position_limits[1][0] == np.inf
    # rotation about z of a link with izz = 0.1 about its COM at 0.5 m: 0.1 + 1·0.5²
    np.testing.assert_allclose(r.mass_matrix([123.0]), [[0.35]], rtol=1e-14)


# ---- gravity, damping, input matrix ------------------------------------------------------
def two_link_grad_V_relative(r, g):
    """∇V in the URDF's relative angles: V = g[(m₂ l₁ + ½ m₁ l₁) sin r₁ + ½ m₂ l₂ sin(r₁ + r₂)]."""
    return g * np.array([4.5 * np.cos(r[0]) + 1.5 * np.cos(r[0] + r[1]), 1.5 * np.cos(r[0] + r[1])])


def test_gravity_default_and_override(get_model):
    default = get_model("two_link_vertical")
    assert default.gravity == pytest.approx(9.81, rel=1e-15)
    np.testing.assert_array_equal(default.model.gravity.linear, [0.0, 0.0, -9.81])
    r = np.array([0.4, -1.1])
    np.testing.assert_allclose(
        default.potential_gradient(r), two_link_grad_V_relative(r, 9.81), rtol=1e-13
    )
    paper = load_robot("two_link_vertical", gravity=9.8)
    assert paper.gravity == pytest.approx(9.8, rel=1e-15)
    np.testing.assert_allclose(
        paper.potential_gradient(r), two_link_grad_V_relative(r, 9.8), rtol=1e-13
    )
    zero = load_robot("two_link_vertical", gravity=0.0)
    np.testing.assert_array_equal(zero.potential_gradient(r), [0.0, 0.0])
    assert zero.potential(r) == 0.0
    np.testing.assert_allclose(
        zero.forward_dynamics(r, [0.0, 0.0], [0.0, 0.0]), [0.0, 0.0], atol=1e-15
    )
    moon = load_robot("ur5", gravity=1.62)
    q = np.linspace(-1, 1, 6)
    g_expected = get_model("ur5").potential_gradient(q) * 1.62 / 9.81
    np.testing.assert_allclose(
        moon.potential_gradient(q), g_expected, atol=1e-13 * np.abs(g_expected).max()
    )


def urdf_damping(urdf_path: str) -> dict[str, float]:
    root = ElementTree.parse(urdf_path).getroot()
    out = {}
    for j in root.findall("joint"):
        dyn = j.find("dynamics")
        out[j.get("name")] = float(dyn.get("damping", 0.0)) if dyn is not None else 0.0
    return out


@pytest.mark.parametrize("name", ["two_link_vertical", "xarm7", "z1", "panda", "ur5"])
def test_damping_from_urdf(get_model, name):
    r = get_model(name)
    table = urdf_damping(r.info.urdf_path)
    expected = np.diag([table[j] for j in r.joint_names])
    np.testing.assert_array_equal(r.damping_matrix(np.zeros(r.nv)), expected)
    np.testing.assert_array_equal(r.terms(np.zeros(r.nv)).D0, expected)
    if name == "xarm7":
        np.testing.assert_array_equal(np.diag(expected), [10, 10, 5, 5, 5, 2, 2])
    if name == "z1":
        np.testing.assert_array_equal(np.diag(expected), [1, 2, 1, 1, 1, 1])


@pytest.mark.parametrize(
    "damping, expected",
    [
        (0.5, 0.5 * np.eye(2)),
        (0.0, np.zeros((2, 2))),
        ([0.3, 2.0], np.diag([0.3, 2.0])),
        (np.array([[2.0, 0.5], [0.5, 1.0]]), np.array([[2.0, 0.5], [0.5, 1.0]])),
    ],
    ids=["scalar", "zero", "vector", "matrix"],
)
def test_damping_override(damping, expected):
    r = load_robot("two_link_vertical", damping=damping)
    np.testing.assert_allclose(r.damping_matrix([0.1, 0.2]), expected, rtol=1e-15)
    np.testing.assert_allclose(r.terms([0.1, 0.2]).D0, expected, rtol=1e-15)


def test_input_matrix_default_and_override():
    assert np.array_equal(load_robot("two_link_vertical").input_matrix([0.0, 0.0]), np.eye(2))
    G0 = np.array([[1.0, -1.0], [0.0, 1.0]])
    r = load_robot("two_link_vertical", input_matrix=G0)
    np.testing.assert_array_equal(r.input_matrix([0.1, 0.2]), G0)
    np.testing.assert_array_equal(r.terms([0.1, 0.2]).G0, G0)


# ---- bad input ---------------------------------------------------------------------------
def raises(exc_type, match):
    """pytest.raises that also checks the error belongs to the library's hierarchy."""
    assert issubclass(exc_type, IsstrackError)
    return pytest.raises(exc_type, match=match)


def test_malformed_xml_string():
    with raises(URDFError, match=r"malformed URDF \(<xml string>\).*mismatched tag"):
        load_robot('<robot name="x"><link name="a"></robot>')


def test_malformed_xml_file(tmp_path):
    bad = tmp_path / "broken.urdf"
    bad.write_text('<robot name="x"><link name="a">', encoding="utf-8")
    with raises(URDFError, match=r"malformed URDF .*broken\.urdf"):
        load_robot(bad)


def test_xml_that_is_not_a_urdf():
    with raises(URDFError, match=r"root element is <sdf>, expected <robot>"):
        load_robot('<sdf version="1.6"><model name="m"/></sdf>')
    with raises(URDFError, match="has no links"):
        load_robot('<robot name="empty"></robot>')


@pytest.mark.parametrize(
    "missing", ["/no/such/dir/arm.urdf", "missing_robot.urdf", Path("/no/such/arm.urdf")]
)
def test_missing_file(missing):
    with raises(
        URDFError,
        match=r"URDF file not found: .*arm\.urdf|URDF file not found: missing_robot\.urdf",
    ):
        load_robot(missing)


def test_unknown_robot_name():
    with raises(
        RobotNotFoundError, match=r"'no_such_robot' is not a URDF file and not a known robot"
    ) as info:
        load_robot("no_such_robot")
    assert "two_link_vertical" in str(info.value) and "panda" in str(info.value)
    with raises(RobotNotFoundError, match="Did you mean panda"):
        load_robot("pand")


def test_source_of_wrong_type():
    with raises(
        URDFError, match="source must be a URDF path, URDF XML string or robot name, got int"
    ):
        load_robot(42)


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_floating_and_planar_joints_rejected(kind):
    xml = robot(link("world", None), link("body"), joint("root", kind, "world", "body"))
    with raises(UnsupportedJointError, match=rf"joint 'root' is of type '{kind}'.*fixed-base"):
        load_robot(xml)


def test_floating_root_under_a_revolute_arm_rejected():
    xml = robot(
        link("world", None),
        link("base"),
        link("a"),
        joint("float_base", "floating", "world", "base", extra=""),
        joint("j1", "revolute", "base", "a"),
    )
    with raises(UnsupportedJointError, match="'float_base' is of type 'floating'"):
        load_robot(xml)


def _arm_to(tip: str, name: str, axis: str) -> str:
    """A two-joint arm: base → a by j1 (about y), a → the link ``tip`` by joint ``name``."""
    return robot(
        link("base", None),
        link("a"),
        tip,
        joint("j1", "revolute", "base", "a", axis="0 1 0"),
        joint(name, "revolute", "a", "tip", axis=axis),
    )


def test_massless_branch_is_singular():
    """A joint whose child has no inertial and nothing beyond it: M is singular, joint is named."""
    for tip in (link("tip", None), link("tip", 0.0)):
        xml = _arm_to(tip, "j_empty", "0 1 0")
        with raises(
            SingularMassMatrixError, match=r"singular .*joint\(s\) j_empty move no mass"
        ) as info:
            load_robot(xml)
        assert "j1," not in str(info.value) and "locked_joints" in str(info.value)
        assert "point masses" not in str(info.value)  # (nothing there has mass)
    # locking the massless joint is the fix the message suggests
    assert load_robot(xml, locked_joints=("j_empty",)).nv == 1


def test_lock_unknown_joint():
    with raises(
        ModelError, match=r"cannot lock joint 'elbow': no such joint\. Joints are: .*elbow_joint"
    ):
        load_robot("ur5", locked_joints=("elbow",))


def test_lock_everything_or_with_a_string():
    with raises(ModelError, match="no movable joint left"):
        load_robot(ONE_LINK, locked_joints=("j1",))
    with raises(ConfigurationError, match="sequence of joint names, not a string"):
        load_robot("two_link_vertical", locked_joints="joint1")


@pytest.mark.parametrize(
    "damping, fragment",
    [
        (-1.0, "damping must be positive semidefinite; its smallest eigenvalue is -1"),
        ([1.0, -0.5], "damping must be positive semidefinite"),
        ([[1.0, 2.0], [2.0, 1.0]], "damping must be positive semidefinite"),
        ([[1.0, 0.5], [0.0, 1.0]], "damping must be symmetric"),
        ([1.0, 2.0, 3.0], r"damping must have shape \(2,\)"),
        (np.ones((3, 3)), r"damping must have shape \(2, 2\)"),
        ([np.nan, 1.0], "damping contains NaN or inf"),
    ],
)
def test_invalid_damping(damping, fragment):
    with raises(ConfigurationError, match=fragment):
        load_robot("two_link_vertical", damping=damping)


@pytest.mark.parametrize(
    "G0, fragment",
    [
        ([[1.0, 2.0], [2.0, 4.0]], "input_matrix G0 must be invertible"),
        (np.zeros((2, 2)), "input_matrix G0 must be invertible"),
        (np.eye(3), r"input_matrix must have shape \(2, 2\)"),
        ([[1.0, np.inf], [0.0, 1.0]], "input_matrix contains NaN or inf"),
    ],
)
def test_invalid_input_matrix(G0, fragment):
    with raises(ConfigurationError, match=fragment):
        load_robot("two_link_vertical", input_matrix=G0)


@pytest.mark.parametrize("g", [np.nan, np.inf])
def test_invalid_gravity(g):
    with raises(ConfigurationError, match="gravity must be finite"):
        load_robot("two_link_vertical", gravity=g)


# ---- default locks of unknown URDFs (issue 7) ------------------------------------------------
FINGER_LIMIT = '<limit lower="0" upper="0.04" effort="10" velocity="1"/>'


def arm_with_tip(*tip: str) -> str:
    """A 2-joint arm base → a → b, with ``tip`` parts hanging off b."""
    return robot(
        link("base", None),
        link("a"),
        link("b"),
        joint("j1", "revolute", "base", "a", axis="0 1 0"),
        joint("j2", "revolute", "a", "b", axis="0 1 0"),
        *tip,
    )


def load_warned(xml, **kwargs):
    from isstrack_pin.exceptions import DefaultLockWarning

    with pytest.warns(DefaultLockWarning) as record:
        model = load_robot(xml, **kwargs)
    return model, " ".join(str(w.message) for w in record)


def test_unknown_urdf_locks_gripper_joints_by_name_with_a_notice():
    xml = arm_with_tip(
        link("claw_base", 0.2),
        joint("left_jaw", "revolute", "b", "claw_base", axis="1 0 0"),
    )
    model, notice = load_warned(xml)
    assert model.joint_names == ("j1", "j2")
    assert model.info.locked_joints == ("left_jaw",)
    assert model.info.default_locked_joints == ("left_jaw",)
    assert "left_jaw" in notice and "default_locks=False" in notice
    full = load_robot(xml, default_locks=False)
    assert full.joint_names == ("j1", "j2", "left_jaw") and full.info.locked_joints == ()


def test_short_prismatic_stroke_at_the_end_is_a_finger_a_long_one_is_not():
    xml = arm_with_tip(link("pad", 0.05), joint("slide", "prismatic", "b", "pad", FINGER_LIMIT))
    model, notice = load_warned(xml)
    assert model.nv == 2 and "slide" in notice
    long_stroke = '<limit lower="-1" upper="1" effort="10" velocity="1"/>'
    xml = arm_with_tip(link("pad", 0.05), joint("slide", "prismatic", "b", "pad", long_stroke))
    assert load_robot(xml).joint_names == ("j1", "j2", "slide")
    # a short prismatic joint in the middle of the chain is part of the arm
    xml = robot(
        link("base", None),
        link("a"),
        link("b"),
        joint("slide", "prismatic", "base", "a", FINGER_LIMIT),
        joint("j2", "revolute", "a", "b", axis="0 1 0"),
    )
    assert load_robot(xml).joint_names == ("slide", "j2")


def test_joints_below_a_hand_link_are_locked_with_their_subtree():
    xml = arm_with_tip(
        link("hand", 0.3),
        link("k1", 0.05),
        link("k2", 0.05),
        joint("hand_mount", "fixed", "b", "hand", extra=""),
        joint("knuckle", "revolute", "hand", "k1", axis="1 0 0"),
        joint("tip", "revolute", "k1", "k2", axis="1 0 0"),
    )
    model, notice = load_warned(xml)
    assert model.joint_names == ("j1", "j2")
    assert model.info.locked_joints == ("knuckle", "tip")
    assert "knuckle, tip" in notice


def test_a_robot_that_is_only_a_gripper_keeps_its_joints():
    xml = robot(
        link("palm", None),
        link("f1", 0.05),
        link("f2", 0.05),
        joint("finger_1", "prismatic", "palm", "f1", FINGER_LIMIT, axis="1 0 0"),
        joint("finger_2", "prismatic", "palm", "f2", FINGER_LIMIT, axis="-1 0 0"),
    )
    assert load_robot(xml).joint_names == ("finger_1", "finger_2")


def test_mimic_joints_are_locked_with_a_notice():
    mimic = LIMIT.replace("/>", '/><mimic joint="j2" multiplier="1" offset="0"/>', 1)
    xml = arm_with_tip(link("c"), joint("j3", "revolute", "b", "c", mimic, axis="0 1 0"))
    model, notice = load_warned(xml)
    assert model.joint_names == ("j1", "j2")
    assert "<mimic>" in notice and "j3" in notice
    from isstrack_pin.exceptions import DefaultLockWarning

    with pytest.warns(DefaultLockWarning, match="j3 are kept as independent coordinates"):
        assert load_robot(xml, default_locks=False).nv == 3


def test_locked_joints_add_to_the_default_locks():
    xml = arm_with_tip(link("pad", 0.05), joint("finger", "prismatic", "b", "pad", FINGER_LIMIT))
    model, _ = load_warned(xml, locked_joints=["j1"])
    assert model.joint_names == ("j2",)
    assert model.info.locked_joints == ("finger", "j1")
    assert load_robot("panda", locked_joints=["panda_joint1"]).nv == 6  # the table's defaults too
    only_j1 = load_robot(xml, locked_joints=["j1"], default_locks=False)
    assert only_j1.joint_names == ("j2", "finger")


def test_pybullet_panda_gets_its_fingers_locked():
    """A real third-party file: pybullet_data's Panda (not described to the library)."""
    import pybullet_data  # in the `test` extra

    path = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
    model, notice = load_warned(path)
    assert model.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert "panda_finger_joint1" in notice and "panda_finger_joint2" in notice
    model, _ = load_warned(path, locked_joints=["panda_joint1"])
    assert model.nv == 6 and "panda_finger_joint1" in model.info.locked_joints


def test_spherical_joint_inside_the_chain_is_named_with_its_place():
    xml = robot(
        link("base", None),
        link("a"),
        link("b"),
        joint("j1", "revolute", "base", "a"),
        joint("ball", "spherical", "a", "b", extra=""),
    )
    with raises(UnsupportedJointError, match="'ball' is of type 'spherical'") as info:
        load_robot(xml)
    msg = str(info.value)
    assert "'ball' is of type 'spherical'" in msg and "'a' and 'b'" in msg
    assert "inside the chain" in msg and "root joint" not in msg and "floating" not in msg


def test_a_directory_is_not_a_missing_file(tmp_path):
    (tmp_path / "arm.urdf").write_text(ONE_LINK)
    with raises(URDFError, match=r"is a directory, not a URDF file.*arm\.urdf"):
        load_robot(tmp_path)


def test_a_folder_named_like_a_robot_does_not_hide_the_robot(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "two_link_vertical").mkdir()  # e.g. an earlier --out folder
    assert load_robot("two_link_vertical").nv == 2


ASCII_STL = """solid t
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 0.1 0 0
vertex 0 0.1 0
endloop
endfacet
endsolid t
"""


def test_package_dirs_find_package_meshes(tmp_path):
    from isstrack_pin.visualization.visual_model import build_visual_model

    (tmp_path / "pkgs" / "mypkg" / "meshes").mkdir(parents=True)
    (tmp_path / "pkgs" / "mypkg" / "meshes" / "tri.stl").write_text(ASCII_STL)
    visual = (
        '<visual><geometry><mesh filename="package://mypkg/meshes/tri.stl"/></geometry></visual>'
    )
    xml = ONE_LINK.replace('<link name="a">', f'<link name="a">{visual}')
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "arm.urdf").write_text(xml)
    plain = load_robot(tmp_path / "elsewhere" / "arm.urdf")
    with pytest.warns(IsstrackWarning, match="visual meshes.*--package-dir"):
        build_visual_model(plain)  # falls back to simpler geometry, says how to find them
    found = load_robot(tmp_path / "elsewhere" / "arm.urdf", package_dirs=[tmp_path / "pkgs"])
    assert found.info.package_dirs[0] == str((tmp_path / "pkgs").resolve())
    assert str((tmp_path / "elsewhere").resolve()) in found.info.package_dirs
    with warnings.catch_warnings():
        warnings.simplefilter("error", IsstrackWarning)  # found: no fallback notice
        geom = build_visual_model(found)
    assert geom.ngeoms == 1 and geom.geometryObjects[0].meshPath.endswith("tri.stl")
    with raises(ConfigurationError, match="is not a directory"):
        load_robot(ONE_LINK, package_dirs=[tmp_path / "nope"])


def test_urdf_yourdfpy_cannot_write_back_still_loads_or_fails_cleanly():
    """icub's URDF has elements yourdfpy cannot write back; with nothing to rewrite Pinocchio
    reads the original file, and the robot's real problem is reported: its neck links are
    point masses (1.34 kg and less, inertia tensors ~1e-35), so the neck's rotation about an
    axis through them moves nothing."""
    from isstrack_pin.exceptions import SingularMassMatrixError

    with pytest.raises(SingularMassMatrixError, match=r"neck_yaw move no mass or inertia .*point"):
        load_robot("icub")


def test_a_point_mass_on_its_joint_axis_is_named_as_such():
    """A link with mass but a zero inertia tensor, its centre of mass on its joint's axis: M is
    singular, and the message says what to give the link (an <inertial> it already has would
    not be the fix)."""
    point = (
        '<link name="tip"><inertial><origin xyz="0 0 0"/><mass value="1.0"/>'
        '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'
    )
    xml = _arm_to(point, "j_point", "0 0 1")
    with raises(
        SingularMassMatrixError, match=r"j_point move no mass or inertia \(what they "
    ) as info:
        load_robot(xml)
    assert "non-zero inertia tensor" in str(info.value) and "j1" not in str(info.value)


def test_yourdfpy_is_imported_only_when_a_urdf_is_parsed():
    """yourdfpy brings trimesh and scipy.spatial (about 1 s in a fresh process): the models,
    the paper's closed-form arm and the controller do not need it; parsing a URDF does."""
    import subprocess
    import sys

    code = (
        "import sys, isstrack_pin\n"
        "import isstrack_pin.models\n"
        "isstrack_pin.paper_model('closed_form'), isstrack_pin.ISSTrackingController\n"
        "print('yourdfpy' in sys.modules, 'trimesh' in sys.modules)\n"
        "isstrack_pin.load_robot('two_link_vertical')\n"
        "print('yourdfpy' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False", "True"]
