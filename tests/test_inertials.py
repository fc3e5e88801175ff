"""The URDF inertial check (models/inertials.py): broken numbers and impossible bodies are
refused naming the link and the value; real files, rounding and CAD noise still load."""

from __future__ import annotations

import glob
import os
import warnings
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
import pytest

from isstrack_pin import IsstrackError, known_robots, load_robot
from isstrack_pin.exceptions import InertialError, SingularMassMatrixError, URDFError
from isstrack_pin.models.inertials import NOISE, ROUNDING, check_urdf_inertials
from isstrack_pin.models.robots import robot_urdf_path

LIMIT = '<limit lower="-3" upper="3" effort="10" velocity="10"/>'
GOOD = {"xyz": "0.5 0 0", "rpy": "0 0 0", "mass": "1", "ixx": "0.01", "iyy": "0.1", "izz": "0.1"}


def inertial(**values: str | None) -> str:
    """An <inertial> from GOOD with ``values`` replaced; None leaves the attribute out."""
    v = {**GOOD, "ixy": "0", "ixz": "0", "iyz": "0", **values}
    origin = " ".join(f'{k}="{v[k]}"' for k in ("xyz", "rpy") if v[k] is not None)
    inertia = " ".join(
        f'{k}="{v[k]}"' for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz") if v[k] is not None
    )
    mass = "" if v["mass"] is None else f'<mass value="{v["mass"]}"/>'
    return f"<inertial><origin {origin}/>{mass}<inertia {inertia}/></inertial>"


def arm(arm_inertial: str, *extra: str, base_inertial: str = "") -> str:
    """base --j1 (revolute z)--> arm, plus ``extra`` links and joints."""
    return (
        f'<robot name="t"><link name="base">{base_inertial}</link>'
        f'<link name="arm">{arm_inertial}</link>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>'
        f'<axis xyz="0 0 1"/>{LIMIT}</joint>{"".join(extra)}</robot>'
    )


def flange(flange_inertial: str) -> tuple[str, str]:
    """A link welded (fixed joint) to ``arm``, as pybullet_data's Panda has panda_link8."""
    return (
        f'<link name="flange">{flange_inertial}</link>',
        '<joint name="weld" type="fixed"><parent link="arm"/><child link="flange"/></joint>',
    )


# ---- values that are not finite numbers: urdfdom drops the inertial -------------------------
NOT_NUMBERS = [
    ({"mass": "nan"}, '<mass value="nan"> is not a finite number'),
    ({"mass": "inf"}, '<mass value="inf"> is not a finite number'),
    ({"mass": "1e400"}, '<mass value="1e400"> is not a finite number'),
    ({"mass": "abc"}, '<mass value="abc"> is not a number'),
    ({"mass": "1,5"}, '<mass value="1,5"> is not a number'),
    ({"mass": None}, "<inertial> has no <mass>"),
    ({"ixx": "nan"}, '<inertia ixx="nan"> is not a finite number'),
    ({"iyz": "-inf"}, '<inertia iyz="-inf"> is not a finite number'),
    ({"izz": "0.1.2"}, '<inertia izz="0.1.2"> is not a number'),
    ({"ixy": None}, "<inertia> has no ixy"),
    ({"xyz": "nan 0 0"}, '<origin xyz="nan 0 0"> is not three finite numbers'),
    ({"xyz": "0 0 x"}, '<origin xyz="0 0 x"> is not three finite numbers'),
    ({"xyz": "0 0"}, '<origin xyz="0 0"> is not three finite numbers'),
    ({"rpy": "0 nan 0"}, '<origin rpy="0 nan 0"> is not three finite numbers'),
]


@pytest.mark.parametrize(("values", "says"), NOT_NUMBERS)
def test_values_that_are_not_finite_numbers_are_refused(values, says):
    xml = arm(inertial(**values))
    for check in (True, False):  # refused even when the physics check is off
        with pytest.raises(InertialError) as info:
            load_robot(xml, check_inertials=check)
        msg = str(info.value)
        assert "\n" not in msg and "link 'arm'" in msg and says in msg, msg


def test_why_not_finite_numbers_must_be_refused(capfd):
    """The trap the check closes: urdfdom prints to stderr and Pinocchio builds the robot with
    that link's inertial dropped (mass 0): half a robot, without an exception."""
    for values in ({"mass": "nan"}, {"xyz": "nan 0 0"}, {"ixx": "abc"}):
        model = pin.buildModelFromXML(arm(inertial(**values)))
        assert model.inertias[1].inertia[0, 0] == 0.0  # the 0.01 kg·m² of 'arm' is gone
    assert "Could not parse inertial element for Link [arm]" in capfd.readouterr().err
    assert pin.buildModelFromXML(arm(inertial())).inertias[1].mass == 1.0


def test_missing_inertia_element_is_refused():
    xml = arm('<inertial><mass value="1"/></inertial>')
    with pytest.raises(InertialError, match=r"link 'arm': <inertial> has no <inertia>"):
        load_robot(xml)


# ---- numbers no rigid body has ---------------------------------------------------------------
IMPOSSIBLE = [
    ({"mass": "-1"}, "its mass -1 kg is negative"),
    ({"mass": "0"}, "zero mass but a non-zero inertia (ixx=0.01"),
    ({"ixx": "-0.01"}, "(ixx=-0.01 ixy=0 ixz=0 iyy=0.1 iyz=0 izz=0.1 kg·m²) is not positive semi"),
    # positive diagonal, eigenvalues 0.3, 0.1, -0.1
    ({"ixx": "0.1", "ixy": "0.2"}, "not positive semi-definite: principal moments -0.1, 0.1, 0.3"),
    ({"ixx": "0.3"}, "breaks the triangle inequality: principal moments 0.1 + 0.1 < 0.3"),
]


@pytest.mark.parametrize(("values", "says"), IMPOSSIBLE)
def test_impossible_bodies_are_refused_naming_link_and_value(values, says):
    xml = arm(inertial(**values))
    with pytest.raises(InertialError) as info:
        load_robot(xml)
    msg = str(info.value)
    assert "\n" not in msg and "link 'arm'" in msg and says in msg, msg
    assert "check_inertials=False" in msg  # the way past
    assert isinstance(info.value, URDFError)


def test_negative_mass_names_the_mass_not_a_singular_matrix():
    """Before the check, a negative mass ended in "the mass matrix is singular … move no
    mass", which names the wrong cause."""
    xml = arm(inertial(mass="-1"))
    with pytest.raises(IsstrackError) as info:
        load_robot(xml)
    assert not isinstance(info.value, SingularMassMatrixError)
    assert "negative" in str(info.value) and "singular" not in str(info.value)


def test_check_inertials_false_loads_the_numbers_as_written():
    """The triangle-breaking inertia is loaded unchanged: M = izz + m·d² (d = 0.5 m)."""
    model = load_robot(arm(inertial(ixx="0.3")), check_inertials=False)
    assert model.mass_matrix(np.zeros(1))[0, 0] == pytest.approx(0.1 + 0.25, rel=1e-14)


# ---- what must still load --------------------------------------------------------------------
def test_massless_welded_link_carries_its_inertia_into_its_body():
    """Zero mass with inertia is fine on a link welded to a link with mass (pybullet_data's
    Panda flange): Pinocchio adds it to that body, M = 0.1 + 1·0.5² + 0.05 kg·m²."""
    link, weld = flange(inertial(mass="0", xyz="0 0 0", ixx="0.05", iyy="0.05", izz="0.05"))
    model = load_robot(arm(inertial(), link, weld))
    assert model.mass_matrix(np.zeros(1))[0, 0] == pytest.approx(0.4, rel=1e-14)
    # the same flange on a massless arm: a moving body with inertia and no mass
    with pytest.raises(InertialError, match=r"link 'arm': it has zero mass .* no link welded"):
        load_robot(arm(inertial(mass="0"), link, weld))
    # zero mass and zero inertia (a frame) is fine anywhere
    frame, weld = flange(inertial(mass="0", ixx="0", iyy="0", izz="0"))
    assert load_robot(arm(inertial(), frame, weld)).nv == 1


def test_links_welded_to_the_fixed_base_get_only_the_number_check():
    """Their inertia never enters M(q) or V(q): placeholder values (pybullet_data's iiwa and
    cartpole give the base zero mass and unit inertia) load, broken numbers do not."""
    for base in (inertial(mass="0", ixx="1"), inertial(mass="-1"), inertial(ixx="5")):
        assert load_robot(arm(inertial(), base_inertial=base)).nv == 1
    with pytest.raises(InertialError, match="link 'base': <mass value=\"nan\">"):
        load_robot(arm(inertial(), base_inertial=inertial(mass="nan")))


def test_point_masses_rods_plates_and_cad_noise_load():
    """Limits of real bodies sit on the boundary: a point mass (I = 0), a thin rod (0, a, a),
    a plate (a, b, a + b); iCub's CAD export writes ±5e-20 kg·m² for zero."""
    for values in (
        {"ixx": "0", "iyy": "0", "izz": "0"},
        {"ixx": "0", "iyy": "0.1", "izz": "0.1"},
        {"ixx": "0.03", "iyy": "0.07", "izz": "0.1"},
        {"ixx": "-5.42101e-20", "iyy": "-5.42101e-20", "izz": "0"},
    ):
        other, weld = flange(inertial())  # gives the file its inertia scale
        assert load_robot(arm(inertial(**values), other, weld)).nv == 1, values


def _cloud_inertia(rng: np.random.Generator, shape: str) -> tuple[float, np.ndarray]:
    """Mass and inertia about the centre of mass of random point masses (kg, kg·m²): any
    such inertia is one a rigid body has; lines and planes lie on the boundary."""
    n = int(rng.integers(2, 6))
    pts = rng.standard_normal((n, 3)) * rng.uniform(0.01, 1.0, 3)
    if shape == "plane":
        pts[:, 2] = 0.0
    elif shape == "line":
        pts = np.outer(rng.standard_normal(n), rng.standard_normal(3))
    pts = pts @ np.linalg.qr(rng.standard_normal((3, 3)))[0].T
    m = rng.uniform(0.1, 2.0, n)
    r = pts - m @ pts / m.sum()
    inertia = np.einsum("i,ij,ik->jk", m, r, r)
    return float(m.sum()), np.trace(inertia) * np.eye(3) - inertia


def _element(mass: float, inertia: np.ndarray, digits: int = 17) -> ElementTree.Element:
    values = {
        "mass": mass,
        "ixx": inertia[0, 0],
        "ixy": inertia[0, 1],
        "ixz": inertia[0, 2],
        "iyy": inertia[1, 1],
        "iyz": inertia[1, 2],
        "izz": inertia[2, 2],
    }
    text = {k: f"{v:.{digits - 1}e}" for k, v in values.items()}
    return ElementTree.fromstring(arm(inertial(xyz="0 0 0", **text)))


def test_rounded_inertias_of_real_bodies_load():
    """Every point-cloud inertia (solids, plates, rods) printed with three significant digits
    passes: rounding moves the triangle inequality by up to 0.4 % of the trace, inside
    ROUNDING."""
    rng = np.random.default_rng(7)
    for k in range(600):
        mass, inertia = _cloud_inertia(rng, ("solid", "plane", "line")[k % 3])
        check_urdf_inertials(_element(mass, inertia, digits=3), "cloud")


def test_verdict_is_the_pseudo_inertia_test():
    """Independently of principal moments: a body with mass m > 0 and inertia I about its
    centre of mass exists iff the pseudo-inertia ½tr(I)·1 − I is positive semi-definite
    (Wensing, Kim & Slotine 2017). Random symmetric matrices, away from the tolerance band,
    get that verdict."""
    rng = np.random.default_rng(3)
    verdicts = set()
    for _ in range(400):
        A = rng.standard_normal((3, 3))
        inertia = (A + A.T) / 2 + rng.uniform(0.0, 3.0) * np.eye(3)
        sigma_min = np.linalg.eigvalsh(0.5 * np.trace(inertia) * np.eye(3) - inertia)[0]
        scale = abs(np.trace(inertia))
        if abs(sigma_min) < 2 * ROUNDING * scale:
            continue  # inside the band where rounding is forgiven
        try:
            check_urdf_inertials(_element(1.0, inertia), "random")
            accepted = True
        except InertialError:
            accepted = False
        assert accepted == (sigma_min > 0), (inertia, sigma_min)
        verdicts.add(accepted)
    assert verdicts == {True, False}  # both verdicts were exercised


def test_noise_floor_is_relative_to_the_file():
    """±1e-20 kg·m² is noise next to 0.1 kg·m², not in a file whose inertias are all 1e-20."""
    tiny = inertial(ixx="-5e-20", iyy="1e-20", izz="1e-20")
    assert 5e-20 < NOISE * 0.21  # the flange below sets the scale at trace 0.21
    other, weld = flange(inertial())
    check_urdf_inertials(ElementTree.fromstring(arm(tiny, other, weld)), "noise")
    with pytest.raises(InertialError, match="not positive semi-definite"):
        check_urdf_inertials(ElementTree.fromstring(arm(tiny)), "noise alone")


# ---- the robot files the library knows -------------------------------------------------------
#: example robots whose URDF gives a moving link an impossible inertia. MuJoCo's compiler
#: refuses each of them (tests/test_model_check.py, INVALID_INERTIA), naming the same link.
REFUSED_ROBOTS = {
    "alex_psyonic_hands": "LeftPsyonicAbilityBaseLink",  # triangle, by 4.6 %
    "allegro_left_hand": "link_11.0",  # triangle, by 11 %
    "allegro_right_hand": "link_3.0",
    "hyq": "lf_foot",  # 1e-6 kg foot with a rank-one inertia
    "pr2": "sensor_mount_link",  # (0.001, 0.001, 0.01)
}
#: pybullet_data URDFs refused: xArm6's link3 breaks the triangle inequality by 7.2 %, the
#: mini cheetah's thighs by 2.1 %, spherical_joint_limit.urdf's neck by 67 %.
REFUSED_PYBULLET = {
    "mini_cheetah/mini_cheetah.urdf": "thigh_fr",
    "spherical_joint_limit.urdf": "neck",
    "xarm/xarm6_robot.urdf": "link3",
    "xarm/xarm6_robot_white.urdf": "link3",
    "xarm/xarm6_with_gripper.urdf": "link3",
}


def _refused(files: dict[str, str]) -> dict[str, str]:
    """{name: the link named in the refusal} of the URDF files that the check refuses."""
    refused = {}
    for name, path in files.items():
        try:
            root = ElementTree.parse(path).getroot()
        except ElementTree.ParseError:
            continue  # not well-formed: load_robot refuses it before the check
        try:
            check_urdf_inertials(root, name)
        except InertialError as exc:
            refused[name] = str(exc).split("link '")[1].split("'")[0]
    return refused


def test_example_robots_refused_are_the_impossible_ones():
    files = {}
    for name in known_robots():
        try:
            files[name] = robot_urdf_path(name)[0]
        except IsstrackError:
            continue  # described only as SDF
    assert len(files) > 60
    assert _refused(files) == REFUSED_ROBOTS


def test_pybullet_data_refused_are_the_impossible_ones():
    pybullet_data = pytest.importorskip("pybullet_data")
    root = pybullet_data.getDataPath()
    paths = glob.glob(os.path.join(root, "**", "*.urdf"), recursive=True)
    files = {os.path.relpath(p, root): p for p in paths}
    assert len(files) > 1000
    assert _refused(files) == REFUSED_PYBULLET


def test_mujoco_refuses_the_same_links():
    """MuJoCo's compiler, an independent judge, refuses the refused example robots on the
    very links the check names, and pybullet_data's xArm6 too. MuJoCo has no tolerance for
    rounding: it stops at the xArm's link2 already (0.37 % off), which passes here, before
    link3 (7.2 %)."""
    pytest.importorskip("mujoco")
    pybullet_data = pytest.importorskip("pybullet_data")
    from isstrack_pin.plants.mujoco_plant import MujocoPlant

    xarm = f"{pybullet_data.getDataPath()}/xarm/xarm6_robot.urdf"
    for path, link in [*REFUSED_ROBOTS.items(), (xarm, "link2")]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # default locks of the hands
            model = load_robot(path, check_inertials=False)
        with pytest.raises(IsstrackError, match=rf"Element name '{link}'"):
            MujocoPlant(model)
