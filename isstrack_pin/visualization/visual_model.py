"""The geometry a robot is drawn with: an MJCF robot's geoms as MuJoCo compiles them; a URDF
robot's visual meshes, else its collision geometry, else
plain link frames (a sphere at every joint, a cylinder along every link), with a warning."""

from __future__ import annotations

import warnings

import coal
import numpy as np
import pinocchio as pin

from ..exceptions import IsstrackWarning
from ..models.mjcf.visual import visual_model as mjcf_visual_model
from ..models.pinocchio_model import PinocchioModel

__all__ = ["build_visual_model", "link_frame_model"]

_JOINT_COLOR = np.array([0.95, 0.55, 0.15, 1.0])
_LINK_COLOR = np.array([0.45, 0.52, 0.62, 1.0])


def _urdf_geometry(robot: PinocchioModel, kind: pin.GeometryType) -> pin.GeometryModel:
    """Geometry of ``kind`` of the full URDF, reduced by ``robot``'s locked joints."""
    info = robot.info
    full = pin.buildModelFromXML(info.urdf_xml)
    geom = pin.buildGeomFromUrdfString(
        full, info.urdf_xml, kind, package_dirs=list(info.package_dirs)
    )
    ids = [full.getJointId(j) for j in info.locked_joints]
    if ids:
        _, geoms = pin.buildReducedModel(full, [geom], ids, pin.neutral(full))
        geom = geoms[0]
    return geom


def _cylinder(name: str, joint: int, start: np.ndarray, end: np.ndarray, radius: float):
    """A cylinder from ``start`` to ``end`` (in joint ``joint``'s frame), or None if too short."""
    axis = np.asarray(end, dtype=np.float64) - np.asarray(start, dtype=np.float64)
    length = float(np.linalg.norm(axis))
    if length < 1e-6:
        return None
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])  # coal's cylinder lies along its z axis
    placement = pin.SE3(R, 0.5 * (np.asarray(start) + np.asarray(end)))
    obj = pin.GeometryObject(name, joint, placement, coal.Cylinder(radius, length))
    obj.meshColor = _LINK_COLOR.copy()
    return obj


def link_frame_model(robot: PinocchioModel) -> pin.GeometryModel:
    """Plain link frames of ``robot``: a sphere at the base and at every joint, a cylinder from
    each joint to the next one and to every fixed (tool) frame. Sizes follow the robot's
    longest link (spheres 8 % of it, 1–5 cm)."""
    model = robot.model
    segments = [  # (joint the segment moves with, its end in that joint's frame, end's name)
        (int(model.parents[j]), np.array(model.jointPlacements[j].translation), model.names[j])
        for j in range(1, model.njoints)
    ]
    for frame in model.frames:
        if frame.type == pin.FrameType.FIXED_JOINT:
            segments.append(
                (int(frame.parentJoint), np.array(frame.placement.translation), frame.name)
            )
    longest = max([float(np.linalg.norm(e)) for _, e, _ in segments] + [0.1])
    radius = float(np.clip(0.08 * longest, 0.01, 0.05))
    geom = pin.GeometryModel()
    for j in range(model.njoints):
        sphere = pin.GeometryObject(
            f"frame_{model.names[j]}", j, pin.SE3.Identity(), coal.Sphere(radius)
        )
        sphere.meshColor = _JOINT_COLOR.copy()
        geom.addGeometryObject(sphere)
    for joint, end, name in segments:
        obj = _cylinder(f"link_{model.names[joint]}_{name}", joint, np.zeros(3), end, 0.5 * radius)
        if obj is not None:
            geom.addGeometryObject(obj)
    return geom


def build_visual_model(robot: PinocchioModel) -> pin.GeometryModel:
    """The geometry ``robot`` is drawn with (its locked joints removed).

    An MJCF robot: its geoms as MuJoCo compiles them
    (:func:`isstrack_pin.models.mjcf.visual.visual_model`). A URDF robot: its visual meshes,
    found through the robot's package dirs; if they cannot be found or read, its collision
    geometry, else :func:`link_frame_model`, with an
    :class:`~isstrack_pin.exceptions.IsstrackWarning` saying which and why.
    """
    if robot.info.mjcf_path:
        return mjcf_visual_model(robot)
    try:
        return _urdf_geometry(robot, pin.GeometryType.VISUAL)
    except (RuntimeError, ValueError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    where = robot.info.source
    hint = "add the folder that holds them with --package-dir DIR"
    try:
        geom = _urdf_geometry(robot, pin.GeometryType.COLLISION)
        if geom.ngeoms:
            warnings.warn(
                f"the visual meshes of {where} cannot be loaded ({reason}): drawing its collision "
                f"geometry instead ({hint})",
                IsstrackWarning,
                stacklevel=2,
            )
            return geom
    except (RuntimeError, ValueError):
        pass
    warnings.warn(
        f"the visual meshes of {where} cannot be loaded ({reason}) and it has no usable "
        f"collision geometry: drawing its joints and links as spheres and cylinders ({hint})",
        IsstrackWarning,
        stacklevel=2,
    )
    return link_frame_model(robot)
