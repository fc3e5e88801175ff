"""The visual geometry of an MJCF robot, from MuJoCo's compiled geoms.

Each geom of the robot's bodies that MuJoCo's viewer shows by default (``group`` 0–2, not
fully transparent; all of them when none is) becomes a Pinocchio geometry object on the
same joint and frame as the body in the library's model (:mod:`.build`): spheres,
capsules, cylinders, boxes and ellipsoids from ``geom_size``; meshes from their file, placed
by ``geom_pos``/``geom_quat`` composed with the inverse of the centring MuJoCo applied to the
file's vertices (``mesh_pos``/``mesh_quat``, scale ``mesh_scale``), or from MuJoCo's compiled
vertices when the file is not a format the viewer reads. Colours are the geom's material's
``rgba``, else its own. Planes, height fields and SDFs are not drawn. The model's locked
joints are then removed as in :func:`~.mjcf.load_mjcf`.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import ModuleType
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from ...exceptions import ModelError
from ..pinocchio_model import PinocchioModel
from .build import BodyPlacement, build_model, quaternion_se3
from .checks import gravity_of, joint_parameters
from .robot import MjcfRobot, find_robot, lock_configuration
from .spec import compile_mjcf, mujoco_module

__all__ = ["geometry_model", "visual_model"]

#: mesh files the viewer reads (its compact loader, else Pinocchio's).
_MESH_FILES = {".stl", ".obj", ".dae"}
#: geom groups MuJoCo's viewer shows by default.
_VISIBLE_GROUPS = (0, 1, 2)


def _bvh(vertices: np.ndarray, faces: np.ndarray) -> coal.BVHModelOBBRSS:
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(faces), len(vertices))
    bvh.addVertices(np.ascontiguousarray(vertices, dtype=np.float64))
    bvh.addTriangles(np.ascontiguousarray(faces, dtype=np.int64))
    bvh.endModel()
    return bvh


def _mesh_files(spec: Any, m: Any) -> list[Path | None]:
    """Per compiled mesh, the file it was read from (None: vertices given in the XML)."""
    meshes = list(spec.meshes)
    if len(meshes) != m.nmesh:
        return [None] * m.nmesh
    base = Path(spec.modelfiledir or ".")
    meshdir = Path(spec.meshdir or "")
    files: list[Path | None] = []
    for mesh in meshes:
        if not mesh.file:
            files.append(None)
            continue
        path = Path(mesh.file)
        path = path if path.is_absolute() else base / meshdir / path
        files.append(path if path.is_file() else None)
    return files


def _mesh(m: Any, k: int, file: Path | None) -> tuple[Any, pin.SE3, np.ndarray, str]:
    """(geometry, placement of the file's frame in the geom frame, scale, file path)."""
    adr, num = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
    fadr, fnum = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
    vertices = np.asarray(m.mesh_vert[adr : adr + num], dtype=np.float64)
    faces = np.asarray(m.mesh_face[fadr : fadr + fnum], dtype=np.int64)
    if file is None or file.suffix.lower() not in _MESH_FILES:
        return _bvh(vertices, faces), pin.SE3.Identity(), np.ones(3), ""
    scale = np.asarray(m.mesh_scale[k], dtype=np.float64).copy()
    # MuJoCo centres the scaled file vertices s·v: compiled = Rᵀ(s·v − p), R from mesh_quat
    centring = quaternion_se3(m.mesh_quat[k], m.mesh_pos[k])
    in_file = (vertices @ centring.rotation.T + centring.translation) / scale
    return _bvh(in_file, faces), centring.inverse(), scale, str(file)


def _shape(m: Any, mujoco: ModuleType, g: int):
    kind, size = int(m.geom_type[g]), np.asarray(m.geom_size[g], dtype=np.float64)
    t = mujoco.mjtGeom
    if kind == int(t.mjGEOM_SPHERE):
        return coal.Sphere(float(size[0]))
    if kind == int(t.mjGEOM_CAPSULE):
        return coal.Capsule(float(size[0]), 2.0 * float(size[1]))
    if kind == int(t.mjGEOM_CYLINDER):
        return coal.Cylinder(float(size[0]), 2.0 * float(size[1]))
    if kind == int(t.mjGEOM_BOX):
        return coal.Box(*(2.0 * size))
    if kind == int(t.mjGEOM_ELLIPSOID):
        return coal.Ellipsoid(size.copy())
    return None  # planes, height fields, SDFs: not drawn


def geometry_model(
    spec: Any, m: Any, mujoco: ModuleType, bodies: tuple[int, ...], where: dict[int, BodyPlacement]
) -> pin.GeometryModel:
    """The visual geometry of ``bodies`` on the full Pinocchio model (see the module doc)."""
    members = set(bodies)
    geoms = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in members]
    shown = [g for g in geoms if int(m.geom_group[g]) in _VISIBLE_GROUPS and _rgba(m, g)[3] > 0]
    files = _mesh_files(spec, m)
    model = pin.GeometryModel()
    for g in shown or geoms:
        body = where[int(m.geom_bodyid[g])]
        frame = body.placement * quaternion_se3(m.geom_quat[g], m.geom_pos[g])
        scale, path = np.ones(3), ""
        if int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_MESH):
            k = int(m.geom_dataid[g])
            shape, to_file, scale, path = _mesh(m, k, files[k])
            frame = frame * to_file
        else:
            shape = _shape(m, mujoco, g)
        if shape is None:
            continue
        name = m.geom(g).name or f"geom{g}"
        obj = pin.GeometryObject(f"{name}_{g}", body.joint, body.frame, frame, shape)
        obj.meshPath, obj.meshScale = path, scale
        obj.meshColor = _rgba(m, g)
        obj.overrideMaterial = bool(path)  # MuJoCo's colour, not the file's materials
        model.addGeometryObject(obj)
    return model


def _rgba(m: Any, g: int) -> np.ndarray:
    mat = int(m.geom_matid[g])
    rgba = m.mat_rgba[mat] if mat >= 0 else m.geom_rgba[g]
    return np.asarray(rgba, dtype=np.float64).copy()


def robot_geometry(
    path: str | os.PathLike, locked: tuple[str, ...]
) -> tuple[pin.Model, pin.GeometryModel, MjcfRobot]:
    """(the robot's full Pinocchio model, its visual geometry on it, the robot) as
    :func:`load_mjcf` builds them, without its checks: for the visual model of a robot it
    has loaded (:func:`visual_model`)."""
    mujoco = mujoco_module()
    spec, m = compile_mjcf(path)
    robot = find_robot(m, mujoco, str(path))
    moving = {j for j in robot.joints if robot.joint_name(j) not in locked}
    params = joint_parameters(robot, mujoco, moving, str(path))
    full, where = build_model(
        robot, mujoco, params.armature, params.damping, params.effort, gravity_of(robot, mujoco)
    )
    return full, geometry_model(spec, m, mujoco, robot.bodies, where), robot


def visual_model(robot: PinocchioModel) -> pin.GeometryModel:
    """The geometry an MJCF robot loaded by :func:`~.mjcf.load_mjcf` is drawn with, on its
    (reduced) Pinocchio model.

    Raises:
        ModelError: the file no longer gives the robot the library loaded.
    """
    path = robot.info.mjcf_path
    if not path:
        raise ModelError(f"{robot.info.source} is not an MJCF robot")
    full, geometry, tree = robot_geometry(path, robot.info.locked_joints)
    ids = [full.getJointId(j) for j in robot.info.locked_joints]
    if ids:
        _, reduced = pin.buildReducedModel(full, [geometry], ids, lock_configuration(tree))
        geometry = reduced[0]
    kept = tuple(full.names[i] for i in range(1, full.njoints) if full.names[i] not in
                 robot.info.locked_joints)  # fmt: skip
    if kept != robot.joint_names:
        raise ModelError(f"the MJCF file {path} changed since the robot was loaded: reload it")
    if geometry.ngeoms == 0:
        raise ModelError(f"the MJCF robot {path} has no geom to draw")
    return geometry
