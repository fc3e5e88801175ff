"""``load_robot``: a fixed-base :class:`PinocchioModel` from a URDF file, XML string or robot name.

The URDF is read and rewritten with yourdfpy (``continuous`` joints become unbounded
``revolute`` joints so that q ∈ ℝⁿ), then parsed by Pinocchio; gripper joints of the
example robots and any ``locked_joints`` are locked at zero with ``buildReducedModel``.
"""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..exceptions import (
    ConfigurationError,
    DefaultLockWarning,
    ModelError,
    UnsupportedJointError,
    URDFError,
)
from .default_locks import DefaultLocks, find_default_locks
from .dynamics_parameters import damping_and_input, set_gravity
from .inertials import check_urdf_inertials
from .joint_locks import lock_ids
from .mass_matrix_check import check_mass_matrix
from .mjcf import is_mjcf, load_mjcf
from .pinocchio_model import LoadInfo, PinocchioModel
from .rewrite_cache import cached_rewrite
from .robots import DEFAULT_LOCKED_JOINTS
from .sources import check_package_dirs, resolve_source

if TYPE_CHECKING:
    import yourdfpy

__all__ = ["load_robot"]

_CONTINUOUS_LIMIT = (
    1.0e4  # placeholder |limit| written for converted joints; reset to ±inf in Pinocchio
)
_SUPPORTED = {"revolute", "continuous", "prismatic", "fixed"}


def _unsupported(robot: yourdfpy.Robot, joint, origin: str) -> UnsupportedJointError:
    """The error for a joint of a type outside q ∈ ℝⁿ, saying which joint it is and where."""
    children = {j.child for j in robot.joints}
    at_root = joint.parent not in children
    where = (
        f"the root joint, between links {joint.parent!r} and {joint.child!r}"
        if at_root
        else f"between links {joint.parent!r} and {joint.child!r}, inside the chain"
    )
    if at_root and joint.type in {"floating", "planar"}:
        allowed = "only fixed-base robots with revolute, continuous or prismatic joints"
        fix = "Remove this root joint or make it fixed: the base must be fixed."
    else:
        allowed = "only one-DOF revolute, continuous or prismatic joints (and fixed ones)"
        fix = "Replace it by one-DOF revolute/prismatic joints or make it fixed."
    return UnsupportedJointError(
        f"joint {joint.name!r} is of type {joint.type!r} ({where}; {origin}): {allowed} are "
        f"supported (the paper's q ∈ ℝⁿ). {fix}"
    )


def _rewrite(
    xml: str, origin: str, check_inertials: bool = True
) -> tuple[str, tuple[str, ...], DefaultLocks]:
    """Check the links' inertials (models/inertials.py), parse with yourdfpy, reject
    unsupported joints, turn continuous joints into revolute ones; also returns the joints
    to lock by default."""
    try:  # yourdfpy silently recovers from broken XML: check well-formedness strictly first
        root = ElementTree.fromstring(xml)
    except ElementTree.ParseError as exc:
        raise URDFError(
            f"malformed URDF ({origin}): {exc}. Fix the XML (an editor or `check_urdf` helps)."
        ) from exc
    if root.tag != "robot":
        raise URDFError(
            f"not a URDF ({origin}): the root element is <{root.tag}>, expected <robot>"
        )
    check_urdf_inertials(root, origin, physics=check_inertials)
    return cached_rewrite(xml, check_inertials, lambda: _parse_and_rewrite(xml, origin))


def _parse_and_rewrite(xml: str, origin: str) -> tuple[str, tuple[str, ...], DefaultLocks]:
    """The yourdfpy part of :func:`_rewrite` (kept on disk by :mod:`.rewrite_cache`)."""
    # imported here, not with the module: yourdfpy imports trimesh and scipy.spatial (about
    # 1 s), which a model built without a URDF (PaperArm, MJCF) and the controller never need
    import yourdfpy

    try:
        robot = yourdfpy.URDF.load(
            io.BytesIO(xml.encode("utf-8")),
            build_scene_graph=False,
            load_meshes=False,
            build_collision_scene_graph=False,
            filename_handler=yourdfpy.filename_handler_null,
        )
    except Exception as exc:  # lxml / yourdfpy raise many types for malformed files
        raise URDFError(f"malformed URDF ({origin}): {exc}") from exc
    if not robot.robot.links:
        raise URDFError(f"URDF ({origin}) has no links")
    defaults = find_default_locks(robot.robot)
    converted = []
    for joint in robot.robot.joints:
        if joint.type not in _SUPPORTED:
            raise _unsupported(robot.robot, joint, origin)
        if joint.type == "continuous":
            joint.type = "revolute"
            limit = joint.limit or yourdfpy.Limit()
            joint.limit = yourdfpy.Limit(
                effort=limit.effort if limit.effort is not None else 0.0,
                velocity=limit.velocity if limit.velocity is not None else 0.0,
                lower=-_CONTINUOUS_LIMIT,
                upper=_CONTINUOUS_LIMIT,
            )
            converted.append(joint.name)
    renamed = _rename_links_named_like_joints(robot.robot)
    try:
        return robot.write_xml_string().decode("utf-8"), tuple(converted), defaults
    except Exception as exc:  # yourdfpy cannot write back some elements (icub's)
        if not converted and not renamed:
            return xml, (), defaults  # nothing to rewrite: Pinocchio reads the original
        raise URDFError(
            f"cannot rewrite the URDF ({origin}) to convert its continuous joints "
            f"{', '.join(converted)}: {exc}"
        ) from exc


def _rename_links_named_like_joints(robot: yourdfpy.Robot) -> dict[str, str]:
    """Pinocchio cannot lock a joint whose child link has the joint's name (so100's ``gripper``):
    such links get a ``_link`` suffix; joint names, which the user refers to, stay. Returns the
    renaming."""
    joint_names = {j.name for j in robot.joints}
    renamed = {}
    for link in robot.links:
        if link.name in joint_names:
            renamed[link.name] = f"{link.name}_link"
            link.name = renamed[link.name]
    for joint in robot.joints:
        joint.parent = renamed.get(joint.parent, joint.parent)
        joint.child = renamed.get(joint.child, joint.child)
    return renamed


def _build_full(xml: str, origin: str) -> pin.Model:
    try:
        return pin.buildModelFromXML(xml)
    except (RuntimeError, ValueError) as exc:
        raise URDFError(f"Pinocchio cannot parse the URDF ({origin}): {exc}") from exc


def _default_locks(name: str, defaults: DefaultLocks, origin: str) -> tuple[str, ...]:
    """The table's joints for known robots; else the gripper-like and mimic joints, with a
    one-line notice."""
    if name in DEFAULT_LOCKED_JOINTS:
        return DEFAULT_LOCKED_JOINTS[name]
    if defaults.all:
        origin = Path(origin).name if os.sep in origin else origin  # the file, not its folder
        parts = []
        if defaults.gripper:
            parts.append(f"the gripper-like joint(s) {', '.join(defaults.gripper)}")
        mimic_only = [j for j in defaults.mimic if j not in defaults.gripper]
        if mimic_only:
            parts.append(f"the <mimic> joint(s) {', '.join(mimic_only)}")
        elif defaults.mimic:
            parts[-1] += f" ({len(defaults.mimic)} of them <mimic> joints)"
        warnings.warn(
            f"{origin}: locked {' and '.join(parts)} at zero (default_locks=False keeps them)",
            DefaultLockWarning,
            stacklevel=3,
        )
    return defaults.all


def load_robot(
    source: str | os.PathLike,
    *,
    locked_joints: tuple[str, ...] | list[str] | None = None,
    gravity: float | None = None,
    damping: ArrayLike | None = None,
    input_matrix: ArrayLike | None = None,
    default_locks: bool = True,
    package_dirs: tuple[str | os.PathLike, ...] | list[str | os.PathLike] | None = None,
    check_inertials: bool = True,
) -> PinocchioModel:
    """Load a fixed-base robot as a :class:`PinocchioModel`.

    Args:
        source: a URDF file path, a URDF XML string, an MJCF file path (through MuJoCo's
            compiler, extra ``mujoco``: :mod:`~isstrack_pin.models.mjcf`), or a robot name
            (``"two_link_vertical"`` or an example-robot-data robot such as ``"panda"``,
            ``"ur5"``, ``"kinova"``).
        locked_joints: joints to lock at zero (an MJCF joint: at its ``qpos0``), in addition
            to the default locks.
        default_locks: lock the gripper joints of known robots; for other URDFs the
            gripper-like and ``<mimic>`` joints, for MJCF files the gripper-like and coupled
            hand joints (see :mod:`~isstrack_pin.models.default_locks`), with a
            :class:`~isstrack_pin.exceptions.DefaultLockWarning` naming them. Pass ``False``
            (and no ``locked_joints``) to keep every joint.
        gravity: gravitational acceleration in m/s², pointing along -z (default 9.81).
        damping: D0 as a scalar, a vector of joint coefficients or an (n, n) matrix in
            N·m·s/rad; default: the URDF's ``<dynamics damping>``.
        input_matrix: G0, an invertible (n, n) matrix; default identity.
        package_dirs: more folders searched for ``package://`` meshes (for the visual model),
            before the default ones.
        check_inertials: refuse a URDF link whose mass and inertia no rigid body has
            (negative mass, inertia not positive semi-definite or breaking the triangle
            inequality, inertia without mass; see :mod:`~isstrack_pin.models.inertials`).
            ``False`` loads such numbers as written; values that are not finite numbers are
            refused either way (urdfdom would drop the link's inertial).

    Raises:
        InertialError, URDFError, RobotNotFoundError, UnsupportedJointError,
        SingularMassMatrixError, ModelError, ConfigurationError: with a message saying what
        is wrong and what to do.
    """
    xml, path, source_dirs, name = resolve_source(source)
    origin = name or path or "<xml string>"
    if is_mjcf(xml):  # MuJoCo XML: MuJoCo's compiler (models/mjcf.py)
        if path is None:
            raise URDFError("pass an MJCF robot as a file path (its assets are relative to it)")
        if isinstance(locked_joints, str):
            raise ConfigurationError(
                "locked_joints must be a sequence of joint names, not a string"
            )
        return load_mjcf(
            path,
            locked_joints=tuple(locked_joints or ()),
            gravity=gravity,
            damping=damping,
            input_matrix=input_matrix,
            default_locks_on=default_locks,
        )
    search_dirs = [*check_package_dirs(package_dirs), *source_dirs]
    xml, converted, defaults = _rewrite(xml, origin, check_inertials)
    full = _build_full(xml, origin)
    if isinstance(locked_joints, str):
        raise ConfigurationError("locked_joints must be a sequence of joint names, not a string")
    auto = _default_locks(name, defaults, origin) if default_locks else ()
    locked = auto + tuple(j for j in dict.fromkeys(locked_joints or ()) if j not in auto)
    free_mimic = [j for j in defaults.mimic if j not in locked]
    if free_mimic:
        warnings.warn(
            f"{origin}: the <mimic> joint(s) {', '.join(free_mimic)} are kept as independent "
            "coordinates (default_locks=False)",
            DefaultLockWarning,
            stacklevel=2,
        )
    ids = lock_ids(full, locked)
    model = pin.buildReducedModel(full, ids, pin.neutral(full)) if ids else full
    if model.nv == 0:
        raise ModelError(f"the robot ({origin}) has no movable joint left")
    if model.nq != model.nv:
        raise UnsupportedJointError(
            f"the robot ({origin}) has joints with nq != nv; only 1-DOF joints are supported"
        )
    for jname in converted:
        if model.existJointName(jname):
            idx = model.joints[model.getJointId(jname)].idx_q
            model.lowerPositionLimit[idx] = -np.inf
            model.upperPositionLimit[idx] = np.inf
    set_gravity(model, gravity)
    D0, G0 = damping_and_input(model, damping, input_matrix)
    info = LoadInfo(
        source=origin,
        urdf_path=path,
        locked_joints=locked,
        default_locked_joints=auto,
        converted_joints=converted,
        urdf_xml=xml,
        package_dirs=tuple(dict.fromkeys(search_dirs)),
    )
    robot = PinocchioModel(model, D0, G0, info)
    check_mass_matrix(robot)
    return robot
