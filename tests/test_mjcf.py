"""MJCF robots: load_robot("model.xml") through MuJoCo's compiler, checked against MuJoCo's own
compile of the same, untouched file (mj_fullM, qfrc_bias at q̇ = 0, mj_kinematics, jnt_range)."""

from __future__ import annotations

import importlib.util
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from isstrack_pin import load_robot
from isstrack_pin.exceptions import (
    ConfigurationError,
    DefaultLockWarning,
    MJCFError,
    MJCFWarning,
    ModelError,
    UnsupportedJointError,
    URDFError,
)
from isstrack_pin.models.mjcf import is_mjcf

mujoco = pytest.importorskip("mujoco")  # the [mujoco] extra, part of the test extra

DATA = Path(__file__).parent / "data"
TWO_LINK = DATA / "two_link_vertical.xml"
ARM_HAND = DATA / "mjcf_arm_hand.xml"
ARM_JOINTS = ("yaw", "shoulder", "elbow")
HAND_JOINTS = ("left_knuckle", "left_tip", "right_knuckle", "right_tip")


def quiet_load(path, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_robot(path, **kwargs)


def write(tmp_path: Path, text: str, name: str = "robot.xml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def variant(tmp_path: Path, old: str, new: str, source: Path = TWO_LINK, count: int = 1) -> Path:
    text = source.read_text(encoding="utf-8")
    assert old in text
    if source.parent != tmp_path:
        text = text.replace('meshdir="meshes"', f'meshdir="{source.parent / "meshes"}"')
    return write(tmp_path, text.replace(old, new, count))


# -- MuJoCo's own numbers -------------------------------------------------------------------


class MujocoTruth:
    """The file compiled by MuJoCo, untouched: M, the bias at q̇ = 0 and body poses at the
    library model's q (the model's locked joints and every other joint at qpos0)."""

    def __init__(self, path: Path, joint_names: tuple[str, ...]) -> None:
        self.m = mujoco.MjModel.from_xml_path(str(path))
        self.d = mujoco.MjData(self.m)
        ids = [mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in joint_names]
        assert min(ids) >= 0
        self.ids = ids
        self.qadr = [int(self.m.jnt_qposadr[j]) for j in ids]
        self.dofs = [int(self.m.jnt_dofadr[j]) for j in ids]

    def at(self, q: np.ndarray) -> None:
        self.d.qpos[:] = self.m.qpos0
        self.d.qpos[self.qadr] = q
        self.d.qvel[:] = 0.0
        mujoco.mj_forward(self.m, self.d)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        self.at(q)
        M = np.zeros((self.m.nv, self.m.nv))
        mujoco.mj_fullM(self.m, self.d, M)
        return M[np.ix_(self.dofs, self.dofs)]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        self.at(q)
        return self.d.qfrc_bias[self.dofs].copy()

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.m
        lo = [m.jnt_range[j, 0] if m.jnt_limited[j] else -np.inf for j in self.ids]
        hi = [m.jnt_range[j, 1] if m.jnt_limited[j] else np.inf for j in self.ids]
        return np.array(lo), np.array(hi)


def relative(a: np.ndarray, b: np.ndarray, floor: float) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(a), np.linalg.norm(b), floor))


def sample_configurations(model, truth: MujocoTruth, k: int = 5) -> list[np.ndarray]:
    """qpos0, then ``k`` configurations within the limits (±π where unlimited)."""
    rng = np.random.default_rng(7)
    lo, hi = model.position_limits
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    return [truth.m.qpos0[truth.qadr].copy()] + [rng.uniform(lo, hi) for _ in range(k)]


def worst_errors(model, path: Path) -> tuple[float, float]:
    """Worst relative errors of M and ∇V against MuJoCo over the test configurations; also
    asserts that the position limits are MuJoCo's jnt_range (±inf where unlimited)."""
    truth = MujocoTruth(path, model.joint_names)
    lo, hi = truth.limits()
    np.testing.assert_array_equal(model.position_limits[0], lo)
    np.testing.assert_array_equal(model.position_limits[1], hi)
    err_M = err_g = 0.0
    for q in sample_configurations(model, truth):
        err_M = max(err_M, relative(model.mass_matrix(q), truth.mass_matrix(q), 1e-300))
        # 1e-6 N·m floor: where the gravity torque vanishes (an arm straight up), rounding
        # of 1e-17 is not a relative error
        err_g = max(err_g, relative(model.potential_gradient(q), truth.gravity(q), 1e-6))
    return err_M, err_g


# -- third-party files: dm_control's suite and pybullet_data's mjcf/ -------------------------

#: dm_control suite files → DOF after the default locks.
DM_CONTROL = {
    "acrobot": 2, "cartpole": 2, "pendulum": 1, "reacher": 2, "point_mass": 2, "swimmer": 3,
    "finger": 2, "manipulator": 4,
}  # fmt: skip
#: pybullet_data's mjcf/ files that load → DOF.
PYBULLET_LOADS = {
    "ant": 8, "inverted_double_pendulum": 3, "inverted_pendulum": 2, "pusher": 7,
    "reacher": 2, "striker": 7, "thrower": 7,
}  # fmt: skip
#: pybullet_data's single free bodies (a capsule, a cylinder, ...).
_AXES = ("", "_fromtoX", "_fromtoY", "_fromtoZ")
FREE_BODIES = ("hello_mjcf", *(f"{s}{a}" for s in ("capsule", "cylinder") for a in _AXES))
#: the others → (error type, what the one line says).
PYBULLET_REFUSED = {
    **{name: (UnsupportedJointError, "free joint") for name in FREE_BODIES},
    "ground": (MJCFError, "MuJoCo cannot compile.*not found in tendon"),
    "ground_plane": (MJCFError, "MuJoCo cannot compile.*plane size"),
    "half_cheetah": (MJCFError, "MuJoCo cannot read.*attribute missing"),
    "hopper": (MJCFError, "global coordinates no longer supported"),
    "walker2d": (MJCFError, "global coordinates no longer supported"),
    "humanoid": (MJCFError, "spring"),
    "humanoid_symmetric_no_ground": (MJCFError, "spring"),
    "humanoid_fixed": (MJCFError, "invalid keyword"),
    "humanoid_symmetric": (MJCFError, "material 'geom' not found"),
    "swimmer": (MJCFError, "unrecognized attribute"),
}


def dm_control_file(name: str) -> Path:
    """dm_control's suite file (found without importing dm_control, which starts GLFW)."""
    spec = importlib.util.find_spec("dm_control")
    if spec is None or spec.origin is None:
        pytest.skip("dm-control is not installed (it is part of the test extra)")
    return Path(spec.origin).parent / "suite" / f"{name}.xml"


def pybullet_mjcf(name: str) -> Path:
    pybullet_data = pytest.importorskip("pybullet_data")
    return Path(pybullet_data.getDataPath()) / "mjcf" / f"{name}.xml"


def assert_tree_terms(model, q: np.ndarray) -> None:
    """The compiled kinematic tree takes the model (aligned and unaligned joints, massless
    intermediate bodies): its ∂M/∂q is Pinocchio's and its ∂∇V/∂q the central difference."""
    from isstrack_pin import kernels as _kernels

    assert model.tree is not None
    if not _kernels.AVAILABLE:
        return
    _, dM, H = model.tree.mass_terms(q)
    np.testing.assert_allclose(dM, model.mass_matrix_derivatives(q), atol=1e-12)
    h, eye = 1e-6, np.eye(model.nv)
    fd = [(model.potential_gradient(q + h * e) - model.potential_gradient(q - h * e)) / (2 * h)
          for e in eye]  # fmt: skip
    np.testing.assert_allclose(H, np.array(fd).T, atol=1e-6 * max(1.0, np.abs(H).max()))


@pytest.mark.parametrize("name", sorted(DM_CONTROL))
def test_dm_control_suite_equals_mujoco(name):
    path = dm_control_file(name)
    model = quiet_load(path)
    assert model.nv == DM_CONTROL[name]
    err_M, err_g = worst_errors(model, path)
    assert err_M < 1e-10 and err_g < 1e-10, (err_M, err_g)
    assert_tree_terms(model, np.random.default_rng(5).uniform(-1, 1, model.nv) * 0.2)


def test_pybullet_data_mjcf_files_load_equal_to_mujoco_or_are_refused():
    names = sorted(p.stem for p in pybullet_mjcf("ant").parent.glob("*.xml"))
    assert set(names) == set(PYBULLET_LOADS) | set(PYBULLET_REFUSED)
    for name in names:
        path = pybullet_mjcf(name)
        if name in PYBULLET_REFUSED:
            error, match = PYBULLET_REFUSED[name]
            with pytest.raises(error, match=match) as info:
                quiet_load(path)
            assert "\n" not in str(info.value)
            continue
        model = quiet_load(path)
        assert model.nv == PYBULLET_LOADS[name], name
        err_M, err_g = worst_errors(model, path)
        assert err_M < 1e-10 and err_g < 1e-10, (name, err_M, err_g)


def test_dm_control_features_the_old_parser_got_wrong():
    """Measured on main before: acrobot's M off by a factor 8 (class geom masses ignored),
    cartpole's slider range read as degrees (±0.031 m), a limited="false" hinge kept ±1.571,
    point_mass's two slides in one body one "Composite" joint."""
    acrobot = quiet_load(dm_control_file("acrobot"))
    # two 1 kg capsules (class mass), the first 1 m long: at q = 0 M11 is their inertia
    # about the shoulder, ≈ 1·(1/3 + 0.05²·…) + 1·(1.5² + …) — MuJoCo's, not 8× it
    M = acrobot.mass_matrix(np.zeros(2))
    assert 2.5 < M[0, 0] < 3.2
    cartpole = quiet_load(dm_control_file("cartpole"))
    assert cartpole.joint_kinds == ("prismatic", "revolute")
    np.testing.assert_array_equal(cartpole.position_limits[0], [-1.8, -np.inf])
    manipulator = quiet_load(dm_control_file("manipulator"))
    assert manipulator.position_limits[0][0] == -np.inf  # arm_root: limited="false"
    point_mass = quiet_load(dm_control_file("point_mass"))
    assert point_mass.joint_names == ("root_x", "root_y")
    assert point_mass.joint_kinds == ("prismatic", "prismatic")
    np.testing.assert_allclose(point_mass.position_limits[1], [0.29, 0.29])  # metres
    assert point_mass.joints_outside_limits([0.5, 0.0]) == ["root_x"]


def test_joint_ref_is_a_constant_offset_and_q_is_qpos():
    """finger.xml's proximal hinge has ref = −90°: q is MuJoCo's qpos (the range is in those
    coordinates), and the bodies sit where mj_kinematics puts them."""
    path = dm_control_file("finger")
    model = quiet_load(path)
    truth = MujocoTruth(path, model.joint_names)
    assert truth.m.qpos0[truth.qadr[0]] == pytest.approx(-np.pi / 2)
    assert_bodies_where_mujoco_puts_them(model, truth)


def assert_bodies_where_mujoco_puts_them(model, truth: MujocoTruth) -> None:
    import pinocchio as pin

    data = model.model.createData()
    for q in sample_configurations(model, truth):
        truth.at(q)
        pin.framesForwardKinematics(model.model, data, q)
        checked = 0
        for frame_id, frame in enumerate(model.model.frames):
            if frame.type != pin.FrameType.BODY:
                continue
            name = frame.name.removesuffix("_body")  # a body named like a joint
            body = mujoco.mj_name2id(truth.m, mujoco.mjtObj.mjOBJ_BODY, name)
            if body < 0:
                continue
            pose = data.oMf[frame_id]
            np.testing.assert_allclose(pose.translation, truth.d.xpos[body], atol=1e-12)
            np.testing.assert_allclose(pose.rotation, truth.d.xmat[body].reshape(3, 3), atol=1e-12)
            checked += 1
        assert checked == len({f.name for f in model.model.frames if f.type == pin.FrameType.BODY})


# -- the test arm with a hand (tests/data/mjcf_arm_hand.xml) ---------------------------------


def test_arm_with_hand_loads_to_the_arm_with_one_notice():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        arm = load_robot(ARM_HAND)
    assert arm.joint_names == ARM_JOINTS
    assert arm.info.locked_joints == HAND_JOINTS == arm.info.default_locked_joints
    locks = [w for w in caught if issubclass(w.category, DefaultLockWarning)]
    assert len(locks) == 1
    assert "left_knuckle, left_tip, right_knuckle, right_tip" in str(locks[0].message)
    others = [str(w.message) for w in caught if issubclass(w.category, MJCFWarning)]
    assert others == [
        "MJCF (mjcf_arm_hand.xml): the robot is the body tree of 'base'; the other moving "
        "bodies (target) are not part of it and are ignored"
    ]
    assert all("\n" not in str(w.message) for w in caught)
    err_M, err_g = worst_errors(arm, ARM_HAND)
    assert err_M < 1e-10 and err_g < 1e-10


def test_arm_with_hand_follows_mujoco_exactly():
    """Classes (damping 2, armature 0.05, capsule masses), ref = 20° on the shoulder, an
    unaligned elbow axis through an off-origin anchor, a mesh-weighed link."""
    arm = quiet_load(ARM_HAND)
    truth = MujocoTruth(ARM_HAND, arm.joint_names)
    m = truth.m
    np.testing.assert_array_equal(np.diag(arm.damping_matrix(np.zeros(3))), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(arm.model.armature, [0.05, 0.05, 0.05])
    assert m.qpos0[truth.qadr[1]] == pytest.approx(np.radians(20))
    np.testing.assert_allclose(arm.position_limits[1], np.radians([170, 170, 170]))
    assert arm.model.joints[3].shortname() == "JointModelRevoluteUnaligned"
    assert arm.model.joints[1].shortname() == "JointModelRZ"
    link1 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "link1")
    assert m.body_mass[link1] == pytest.approx(2.0)  # the mesh geom's mass
    assert_bodies_where_mujoco_puts_them(arm, truth)
    # effort limits from the position actuators' forcerange (gear 1)
    np.testing.assert_array_equal(arm.effort_limits, [80.0, 80.0, 80.0])
    assert_tree_terms(arm, np.array([0.3, -0.4, 0.9]))


def test_no_default_locks_keeps_the_hand_and_refuses_its_couplings():
    with pytest.raises(MJCFError, match="spring") as info:
        quiet_load(ARM_HAND, default_locks=False)
    assert "left_tip, right_tip" in str(info.value) and "\n" not in str(info.value)
    # tips locked by hand: the knuckles' equality is what remains, and it says so
    with pytest.raises(MJCFError, match=r"<equality> 'claws' couples .*left_knuckle"):
        quiet_load(ARM_HAND, default_locks=False, locked_joints=("left_tip", "right_tip"))


@pytest.mark.filterwarnings("ignore::isstrack_pin.exceptions.MJCFWarning")
def test_a_locked_joint_with_ref_is_fixed_at_qpos0():
    """Locking the shoulder (ref = 20°) fixes it at qpos0, the file's pose: the model equals
    MuJoCo's with the shoulder there (and the notice says where)."""
    with pytest.warns(DefaultLockWarning, match="at zero"):
        arm = load_robot(ARM_HAND, locked_joints=("shoulder",))
    assert arm.joint_names == ("yaw", "elbow")
    err_M, err_g = worst_errors(arm, ARM_HAND)
    assert err_M < 1e-10 and err_g < 1e-10


@pytest.mark.filterwarnings("ignore::isstrack_pin.exceptions.MJCFWarning")
def test_a_default_locked_joint_with_ref_is_announced_at_qpos0(tmp_path):
    path = variant(tmp_path, 'name="left_knuckle" axis="1 0 0"',
                   'name="left_knuckle" axis="1 0 0" ref="10"', source=ARM_HAND)  # fmt: skip
    with pytest.warns(DefaultLockWarning, match=r"at their pose in the file \(qpos0\)"):
        arm = load_robot(path)
    err_M, err_g = worst_errors(arm, path)
    assert err_M < 1e-10 and err_g < 1e-10


# -- small files, one feature each -------------------------------------------------------------


def test_two_link_mjcf_equals_the_urdf_arm(get_model):
    mjcf = load_robot(TWO_LINK)
    urdf = get_model("two_link_vertical")
    assert mjcf.joint_names == urdf.joint_names
    assert mjcf.info.mjcf_path == str(TWO_LINK.resolve()) and mjcf.info.urdf_xml == ""
    rng = np.random.default_rng(11)
    for q in [np.zeros(2)] + [rng.uniform(-np.pi, np.pi, 2) for _ in range(6)]:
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


def test_armature_is_on_the_diagonal_of_M_in_the_model_and_its_plant(tmp_path, get_model):
    """Armature stays in pin's model.armature, which CRBA and ABA add to M's diagonal;
    MuJoCo's mj_fullM does the same."""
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
    from isstrack_pin.plants.model_check import check_model

    assert check_model(arm, "mujoco").passed(1e-12)


def test_actuator_rotor_armature_and_damping_are_the_joints(tmp_path):
    """MuJoCo 4 adds gear² × an actuator's armature to M and gear² × its damping to the
    passive force, actuation on or off: the library's joint takes them."""
    path = variant(tmp_path, "</worldbody>", '</worldbody><actuator><motor joint="joint2" '
                   'gear="3" armature="0.2" damping="0.5"/></actuator>')  # fmt: skip
    arm = quiet_load(path)
    np.testing.assert_allclose(arm.model.armature, [0.0, 9 * 0.2])
    np.testing.assert_allclose(np.diag(arm.damping_matrix(np.zeros(2))), [1.0, 1.0 + 9 * 0.5])
    err_M, err_g = worst_errors(arm, path)
    assert err_M < 1e-10 and err_g < 1e-10
    from isstrack_pin.plants.model_check import check_model

    # the plant keeps the motor (off) but not its rotor terms twice: the joint has them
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


def test_several_joints_in_one_body_are_one_coordinate_each(tmp_path):
    """A body with a slide along x, a slide along y and a hinge (each with its own range and
    units): three Pinocchio joints, MuJoCo's M and ∇V, MuJoCo's body poses."""
    path = write(tmp_path, """<mujoco><compiler angle="radian"/><worldbody>
      <body name="carriage" pos="0 0 1" euler="0.3 0 0">
        <joint name="x" type="slide" axis="1 0 0" range="-1 1"/>
        <joint name="y" type="slide" axis="0 1 0" ref="0.2"/>
        <joint name="tilt" type="hinge" axis="1 1 0" pos="0.1 0 0" range="-0.5 0.5"/>
        <geom type="box" size="0.1 0.2 0.05" mass="2" pos="0.05 0 0"/>
        <body name="pole" pos="0 0 0.1"><joint name="swing" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="0.5"/></body>
      </body></worldbody></mujoco>""")  # fmt: skip
    model = load_robot(path)
    assert model.joint_names == ("x", "y", "tilt", "swing")
    assert model.joint_kinds == ("prismatic", "prismatic", "revolute", "revolute")
    np.testing.assert_array_equal(model.position_limits[0], [-1, -np.inf, -0.5, -np.inf])
    err_M, err_g = worst_errors(model, path)
    assert err_M < 1e-10 and err_g < 1e-10
    assert_bodies_where_mujoco_puts_them(model, MujocoTruth(path, model.joint_names))
    assert_tree_terms(model, np.array([0.3, -0.2, 0.25, 1.1]))


@pytest.mark.parametrize(
    ("old", "new", "error", "match"),
    [
        ('<joint name="joint1" type="hinge" axis="0 -1 0" range="-3.141592653589793 '
         '3.141592653589793"/>', "<freejoint/>", UnsupportedJointError,
         "root body 'link1' has a free joint"),
        ('name="joint2" type="hinge" axis="0 -1 0" range="-3.141592653589793 3.141592653589793"',
         'name="joint2" type="ball"', UnsupportedJointError, "'joint2' is a ball joint"),
        ('<joint damping="1.0"/>', '<joint damping="1.0" stiffness="5"/>', MJCFError,
         r"joint\(s\) joint1, joint2 have a spring"),
        ("</worldbody>", '</worldbody><equality><joint joint1="joint1" joint2="joint2"/>'
         "</equality>", MJCFError, r"couples the arm joint\(s\) joint1, joint2"),
        ("</worldbody>", '</worldbody><equality><connect body1="tool" body2="world" '
         'anchor="0 0 0"/></equality>', MJCFError, "closes a kinematic loop"),
        ("</worldbody>", '<body name="ball" pos="3 0 0"><freejoint/><geom size="0.1" '
         'mass="1"/></body></worldbody><equality><weld body1="tool" body2="ball"/>'
         "</equality>", MJCFError, r"ties the robot to ball"),
        ("</worldbody>", '</worldbody><tendon><fixed name="t" damping="2"><joint joint="joint1" '
         'coef="1"/></fixed></tendon>', MJCFError, "tendon 't' adds damping forces"),
        ('<joint damping="1.0"/>', '<joint damping="1.0 0.5"/>', MJCFError,
         "nonlinear damping"),
        ("</worldbody>", '</worldbody><actuator><motor joint="joint1" damping="1 2"/>'
         "</actuator>", MJCFError, "actuator 0 has nonlinear damping"),
        ("</worldbody>", '</worldbody><tendon><fixed name="t"><joint joint="joint1" coef="1"/>'
         '<joint joint="joint2" coef="1"/></fixed></tendon><actuator><motor tendon="t" '
         'armature="0.1"/></actuator>', MJCFError, "rotor armature or damping on a "
         "transmission of several joints"),
        ("</mujoco>", "", MJCFError, "MuJoCo cannot read"),
        ('gravity="0 0 -9.81"', 'gravity="0 -9.81"', MJCFError, "MuJoCo cannot read"),
        ('name="joint1" type="hinge"', 'name="joint1" type="free"', UnsupportedJointError,
         "free joint"),
    ],
)  # fmt: skip
def test_unsupported_features_are_one_line_errors(tmp_path, old, new, error, match):
    with pytest.raises(error, match=match) as info:
        quiet_load(variant(tmp_path, old, new))
    assert "\n" not in str(info.value)


def test_what_locking_makes_supported(tmp_path):
    """A spring, a joint coupling, a tendon with damping and a loop on a locked joint are
    not refused: the locked joint is welded, the coupling dropped."""
    for old, new in [
        ('name="joint2" type="hinge"', 'name="joint2" stiffness="3" type="hinge"'),
        ("</worldbody>", '</worldbody><equality><joint joint1="joint2"/></equality>'),
        ("</worldbody>", '</worldbody><tendon><fixed damping="2"><joint joint="joint2" '
         'coef="1"/></fixed></tendon>'),
        ("</worldbody>", '</worldbody><equality><connect body1="tool" body2="link2" '
         'anchor="0 0 0"/></equality>'),
    ]:  # fmt: skip
        model = quiet_load(variant(tmp_path, old, new), locked_joints=("joint2",))
        assert model.joint_names == ("joint1",)


def test_warnings_name_the_real_joints_in_one_line(tmp_path):
    path = variant(tmp_path, '<joint damping="1.0"/>', '<joint damping="1.0" frictionloss="0.1"/>')
    with pytest.warns(MJCFWarning) as caught:
        load_robot(path)
    assert [str(w.message) for w in caught] == [
        "MJCF (robot.xml): the friction loss (frictionloss) of joint(s) joint1, joint2 is "
        "ignored: eq (1) has no dry friction"
    ]
    gravcomp = variant(tmp_path, '<body name="link2" pos="1.0 0 0">',
                       '<body name="link2" pos="1.0 0 0" gravcomp="1">')  # fmt: skip
    with pytest.warns(MJCFWarning, match=r"gravity compensation \(gravcomp\) of link2 is not"):
        load_robot(gravcomp)
    fluid = variant(tmp_path, 'gravity="0 0 -9.81"', 'gravity="0 0 -9.81" density="1.2"')
    with pytest.warns(MJCFWarning, match="fluid forces"):
        load_robot(fluid)
    under = variant(
        tmp_path,
        "</worldbody>",
        '</worldbody><actuator><motor joint="joint2" gear="2"/></actuator>',
    )
    with pytest.warns(MJCFWarning, match=r"actuators do not drive joint\(s\) joint1; .*G0 = I"):
        load_robot(under)
    # a file without actuators leaves the input to the library: no notice
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_robot(TWO_LINK)


def test_other_errors(tmp_path, monkeypatch):
    with pytest.raises(URDFError, match="file path"):
        load_robot(TWO_LINK.read_text(encoding="utf-8"))
    with pytest.raises(ModelError, match=r"no such joint\. Joints are: joint1, joint2"):
        load_robot(TWO_LINK, locked_joints=("elbow",))
    with pytest.raises(ConfigurationError, match="not a string"):
        load_robot(TWO_LINK, locked_joints="joint1")
    with pytest.raises(ModelError, match="no movable joint left"):
        load_robot(TWO_LINK, locked_joints=("joint1", "joint2"))
    with pytest.raises(MJCFError, match="no joint in <worldbody>"):
        load_robot(write(tmp_path, '<mujoco><worldbody><body><geom size="1"/></body>'
                         "</worldbody></mujoco>"))  # fmt: skip
    assert is_mjcf('<?xml version="1.0"?>\n<!-- c -->\n<mujoco model="x"/>')
    assert not is_mjcf("<robot name='x'/>")
    from isstrack_pin.exceptions import MissingExtraError

    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(MissingExtraError, match=r"loading an MJCF robot needs.*\[mujoco\]"):
        load_robot(TWO_LINK)


def test_the_robot_is_the_first_fixed_base_tree(tmp_path):
    """A free ball written before the arm is an object, not the robot; it is named in the
    one warning line."""
    ball = '<body name="ball" pos="2 0 0"><freejoint/><geom size="0.1" mass="1"/></body>'
    path = variant(tmp_path, "<worldbody>", "<worldbody>" + ball)
    with pytest.warns(MJCFWarning, match=r"the other moving bodies \(ball\) are not part of it"):
        model = load_robot(path)
    assert model.joint_names == ("joint1", "joint2")
    err_M, err_g = worst_errors(model, path)
    assert err_M < 1e-10 and err_g < 1e-10


def test_unnamed_joints_get_names(tmp_path):
    path = write(
        tmp_path,
        """<mujoco><worldbody><body name="a"><joint axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.05"/><body name="b" pos="1 0 0">
      <joint axis="0 1 0"/><joint type="slide" axis="1 0 0"/>
      <geom type="sphere" size="0.1"/></body></body></worldbody></mujoco>""",
    )
    model = load_robot(path)
    assert model.joint_names == ("a_joint0", "b_joint0", "b_joint1")
    from isstrack_pin.plants.model_check import check_model

    assert check_model(model, "mujoco").passed(1e-12)


# -- the command line on MJCF files -------------------------------------------------------------


def test_inspect_shows_one_row_per_joint_of_a_body(capsys):
    """point_mass: two slides in one body (was one "Composite" row for two DOF)."""
    from isstrack_pin.cli import main

    assert main(["inspect", str(dm_control_file("point_mass")), "--json"]) == 0
    import json

    joints = json.loads(capsys.readouterr().out)["joints"]
    assert [(j["name"], j["type"], j["kind"]) for j in joints] == [
        ("root_x", "PX", "prismatic"),
        ("root_y", "PY", "prismatic"),
    ]


def test_run_on_point_mass_ends_without_a_traceback(tmp_path, capsys):
    from isstrack_pin.cli import main

    argv = ["run", str(dm_control_file("point_mass")), "--t-end", "0.5", "--no-plots",
            "--no-html", "-q", "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    assert "Traceback" not in capsys.readouterr().err
    assert (tmp_path / "summary.json").is_file()


def test_cli_warnings_are_one_line_each(capsys, tmp_path):
    from isstrack_pin.cli import main

    path = variant(tmp_path, '<joint damping="1.0"/>', '<joint damping="1.0" frictionloss="0.1"/>')
    assert main(["inspect", str(path)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "isstrack: warning: MJCF (robot.xml): the friction loss (frictionloss) of joint(s) "
        "joint1, joint2 is ignored: eq (1) has no dry friction"
    ]
    assert main(["inspect", str(ARM_HAND)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "--no-default-locks keeps them" in err[0]
