"""The visual geometry of MJCF robots from MuJoCo's compiled geoms: where MuJoCo puts every
geom (and every vertex of a mesh file), and the animation of a dm_control file."""

from __future__ import annotations

import importlib.util
import json
import warnings
from pathlib import Path

import browser
import numpy as np
import pinocchio as pin
import pytest

from isstrack_pin import load_robot
from isstrack_pin.visualization.visual_model import build_visual_model

mujoco = pytest.importorskip("mujoco")

DATA = Path(__file__).parent / "data"
ARM_HAND = DATA / "mjcf_arm_hand.xml"


def quiet_load(path, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_robot(path, **kwargs)


def dm_control_file(name: str) -> Path:
    """dm_control's suite file (found without importing dm_control, which starts GLFW)."""
    spec = importlib.util.find_spec("dm_control")
    if spec is None or spec.origin is None:
        pytest.skip("dm-control is not installed (it is part of the test extra)")
    return Path(spec.origin).parent / "suite" / f"{name}.xml"


def mujoco_at(path: Path, model, q: np.ndarray):
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    for name, value in zip(model.joint_names, q, strict=True):
        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
    mujoco.mj_kinematics(m, d)
    return m, d


def geom_poses(model, geometry, q: np.ndarray) -> list[pin.SE3]:
    data, gdata = model.model.createData(), geometry.createData()
    pin.forwardKinematics(model.model, data, q)
    pin.updateGeometryPlacements(model.model, data, geometry, gdata)
    return list(gdata.oMg)


def mujoco_geom(m, obj: pin.GeometryObject) -> int:
    """The geom behind a geometry object (named ``<geom name>_<geom id>``)."""
    return int(obj.name.rsplit("_", 1)[1])


def assert_size(shape, size: np.ndarray) -> None:
    """A coal shape has MuJoCo's geom_size (radius, half-length, half-sides, radii)."""
    import coal

    if isinstance(shape, coal.Sphere):
        assert shape.radius == size[0]
    elif isinstance(shape, (coal.Capsule, coal.Cylinder)):
        assert (shape.radius, shape.halfLength) == (size[0], size[1])
    elif isinstance(shape, coal.Box):
        np.testing.assert_array_equal(shape.halfSide, size)
    elif isinstance(shape, coal.Ellipsoid):
        np.testing.assert_array_equal(shape.radii, size)
    else:
        raise AssertionError(f"unexpected shape {type(shape).__name__}")


@pytest.mark.parametrize("robot", ["arm_hand", "manipulator", "acrobot", "swimmer"])
def test_primitives_sit_where_mujoco_puts_its_geoms(robot):
    path = ARM_HAND if robot == "arm_hand" else dm_control_file(robot)
    model = quiet_load(path)
    geometry = build_visual_model(model)
    rng = np.random.default_rng(3)
    for q in [np.zeros(model.nv), rng.uniform(-1, 1, model.nv)]:
        m, d = mujoco_at(path, model, q)
        drawn = 0
        for obj, pose in zip(geometry.geometryObjects, geom_poses(model, geometry, q), strict=True):
            g = mujoco_geom(m, obj)
            if int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_MESH):
                continue
            np.testing.assert_allclose(pose.translation, d.geom_xpos[g], atol=1e-12)
            np.testing.assert_allclose(pose.rotation, d.geom_xmat[g].reshape(3, 3), atol=1e-12)
            assert_size(obj.geometry, m.geom_size[g])
            drawn += 1
        assert drawn > 0


def test_shown_geoms_are_those_mujocos_viewer_shows():
    """Groups 0–2 and not transparent: the arm's collision mesh (group 3) is not drawn, its
    visual mesh (group 2) is; colours are the geoms'."""
    model = quiet_load(ARM_HAND)
    names = [o.name.rsplit("_", 1)[0] for o in build_visual_model(model).geometryObjects]
    assert "link1_visual" in names and "link1_collision" not in names
    assert len(names) == 1 + 1 + 2 + 1 + 4  # base, link1, link2-3, tool, 4 claw boxes
    swimmer = quiet_load(dm_control_file("swimmer"))  # its inertial box is rgba 0 0 0 0
    assert all(o.meshColor[3] > 0 for o in build_visual_model(swimmer).geometryObjects)


def test_mesh_file_vertices_land_on_mujocos_mesh():
    """MuJoCo centres a mesh (mesh_pos, mesh_quat): the file's vertices, read independently
    (trimesh) and placed by the geometry object, are MuJoCo's world vertices of the geom."""
    import trimesh

    model = quiet_load(ARM_HAND)
    geometry = build_visual_model(model)
    (index,) = [i for i, o in enumerate(geometry.geometryObjects) if o.meshPath]
    obj = geometry.geometryObjects[index]
    assert Path(obj.meshPath) == DATA / "meshes" / "link1.obj"
    file_vertices = np.asarray(trimesh.load(obj.meshPath, process=False).vertices)
    q = np.array([0.7, -0.3, 0.4])
    pose = geom_poses(model, geometry, q)[index]
    placed = (file_vertices * obj.meshScale) @ pose.rotation.T + pose.translation
    m, d = mujoco_at(ARM_HAND, model, q)
    g = mujoco_geom(m, obj)
    k = int(m.geom_dataid[g])
    vert = m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]]
    world = vert @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
    assert np.abs(m.mesh_pos[k]).max() > 1e-3  # MuJoCo did move the mesh
    distance = np.linalg.norm(placed[:, None, :] - world[None, :, :], axis=2)
    assert distance.min(axis=1).max() < 1e-6  # float32 vertices in MuJoCo


def test_locked_hand_is_drawn_welded():
    """The claws (locked) move with the tool: their geoms are on the elbow joint."""
    model = quiet_load(ARM_HAND)
    geometry = build_visual_model(model)
    q = np.array([0.2, 0.5, -0.6])
    m, d = mujoco_at(ARM_HAND, model, q)
    for obj, pose in zip(geometry.geometryObjects, geom_poses(model, geometry, q), strict=True):
        g = mujoco_geom(m, obj)
        if (
            "claw" in m.body(int(m.geom_bodyid[g])).name
            or "tip" in m.body(int(m.geom_bodyid[g])).name
        ):
            assert obj.parentJoint == model.model.getJointId("elbow")
            np.testing.assert_allclose(pose.translation, d.geom_xpos[g], atol=1e-12)


def test_a_dm_control_run_writes_an_animation_of_the_robot(tmp_path, capsys):
    """dm_control's acrobot: `isstrack run` writes animation.html with the robot's geoms, and
    prints only the file's one underactuation notice (no mesh warnings)."""
    from isstrack_pin.cli import main

    out = tmp_path / "acrobot"
    argv = ["run", str(dm_control_file("acrobot")), "--t-end", "0.5", "--no-plots", "-q",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "actuators do not drive joint(s) shoulder" in err[0], err
    page = (out / "animation.html").read_text(encoding="utf-8")
    cmds = browser.commands(page)
    robot = {
        c["path"]
        for c in cmds
        if c["type"] == "set_object" and "/isstrack/robot/visuals/" in c["path"]
    }
    assert len(robot) == 3  # two capsules and the shoulder's cylinder
    if browser.CHROMIUM is None:
        pytest.skip("Chromium is not installed (apt-get install chromium): not rendered")
    (tmp_path / "checked.html").write_text(browser.instrument(page), encoding="utf-8")
    run = browser.start(tmp_path / "checked.html", tmp_path / "acrobot.png").finish()
    assert run.check.get("errors") == [], json.dumps(run.check)
    assert run.check["robot"] == 3 and run.check["ghost"] == 3
