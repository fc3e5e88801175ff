"""``load_robot``: a fixed-base :class:`PinocchioModel` from a URDF file, XML string or robot name.

The URDF is read and rewritten with yourdfpy (``continuous`` joints become unbounded
``revolute`` joints so that q ∈ ℝⁿ), then parsed by Pinocchio; gripper joints of the
example robots and any ``locked_joints`` are locked at zero with ``buildReducedModel``.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
import yourdfpy
from numpy.typing import ArrayLike

from .._validation import as_matrix, as_spd_gain
from ..exceptions import (
    ConfigurationError,
    ModelError,
    SingularMassMatrixError,
    UnsupportedJointError,
    URDFError,
)
from .pinocchio_model import LoadInfo, PinocchioModel, register_visual_builder
from .robots import DEFAULT_LOCKED_JOINTS, robot_urdf_path

__all__ = ["build_visual_model", "load_robot"]

_CONTINUOUS_LIMIT = (
    1.0e4  # placeholder |limit| written for converted joints; reset to ±inf in Pinocchio
)
_SUPPORTED = {"revolute", "continuous", "prismatic", "fixed"}


def _resolve(source: str | os.PathLike) -> tuple[str, str | None, list[str], str]:
    """(xml text, file path or None, package dirs, robot name or '')."""
    if isinstance(source, os.PathLike) or (
        isinstance(source, str) and "<robot" not in source and not source.lstrip().startswith("<")
    ):
        text = os.fspath(source)
        path = Path(text).expanduser()
        looks_like_path = (
            path.suffix.lower() in {".urdf", ".xml"} or os.sep in text or path.exists()
        )
        if looks_like_path:
            if not path.is_file():
                raise URDFError(
                    f"URDF file not found: {path}. Check the path, or pass a robot name."
                )
            try:
                xml = path.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                raise URDFError(f"cannot read URDF file {path}: {exc}") from exc
            return xml, str(path.resolve()), [str(path.resolve().parent)], ""
        urdf_path, package_dirs = robot_urdf_path(text)
        return urdf_path.read_text(encoding="utf-8"), str(urdf_path), package_dirs, text
    if isinstance(source, str):
        return source, None, [], ""
    raise URDFError(
        f"source must be a URDF path, URDF XML string or robot name, got {type(source).__name__}"
    )


def _rewrite(xml: str, origin: str) -> tuple[str, tuple[str, ...]]:
    """Parse with yourdfpy, reject unsupported joints, turn continuous joints into revolute ones."""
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
    converted = []
    for joint in robot.robot.joints:
        if joint.type not in _SUPPORTED:
            raise UnsupportedJointError(
                f"joint {joint.name!r} is of type {joint.type!r}: only fixed-base robots with "
                "revolute, continuous or prismatic joints are supported (the paper's q ∈ ℝⁿ). "
                "Remove the floating/planar root joint or fix the base in the URDF."
            )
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
    _rename_links_named_like_joints(robot.robot)
    return robot.write_xml_string().decode("utf-8"), tuple(converted)


def _rename_links_named_like_joints(robot: yourdfpy.Robot) -> None:
    """Pinocchio cannot lock a joint whose child link has the joint's name (so100's ``gripper``):
    such links get a ``_link`` suffix; joint names, which the user refers to, stay."""
    joint_names = {j.name for j in robot.joints}
    renamed = {}
    for link in robot.links:
        if link.name in joint_names:
            renamed[link.name] = f"{link.name}_link"
            link.name = renamed[link.name]
    for joint in robot.joints:
        joint.parent = renamed.get(joint.parent, joint.parent)
        joint.child = renamed.get(joint.child, joint.child)


def _build_full(xml: str, origin: str) -> pin.Model:
    try:
        return pin.buildModelFromXML(xml)
    except (RuntimeError, ValueError) as exc:
        raise URDFError(f"Pinocchio cannot parse the URDF ({origin}): {exc}") from exc


def _lock_ids(model: pin.Model, locked: tuple[str, ...]) -> list[int]:
    ids = []
    for name in locked:
        if not model.existJointName(name):
            names = [model.names[i] for i in range(1, model.njoints)]
            raise ModelError(
                f"cannot lock joint {name!r}: no such joint. Joints are: {', '.join(names)}"
            )
        ids.append(model.getJointId(name))
    return ids


def _check_mass_matrix(model: PinocchioModel) -> None:
    """Reject models whose M(q) is singular (eq 2), e.g. a joint moving only massless links."""
    rng = np.random.default_rng(0)
    lo, hi = model.position_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    samples = [np.zeros(model.nv)] + [rng.uniform(lo, hi) for _ in range(4)]
    for q in samples:
        M = model.mass_matrix(q)
        w, U = np.linalg.eigh(M)
        if not np.all(np.isfinite(w)) or w[0] <= 1e-10 * max(1.0, w[-1]):
            weak = [model.joint_names[i] for i in np.flatnonzero(np.abs(U[:, 0]) > 0.3)]
            raise SingularMassMatrixError(
                f"the mass matrix is singular (smallest eigenvalue {w[0]:.3g}) "
                f"at q = {np.round(q, 3).tolist()}: joint(s) {', '.join(weak)} move no mass or "
                "inertia. Give their child links an <inertial> or lock them with "
                "locked_joints=(...)."
            )


def load_robot(
    source: str | os.PathLike,
    *,
    locked_joints: tuple[str, ...] | list[str] | None = None,
    gravity: float | None = None,
    damping: ArrayLike | None = None,
    input_matrix: ArrayLike | None = None,
) -> PinocchioModel:
    """Load a fixed-base robot as a :class:`PinocchioModel`.

    Args:
        source: a URDF file path, a URDF XML string, or a robot name (``"two_link_vertical"``
            or an example-robot-data robot such as ``"panda"``, ``"ur5"``, ``"kinova"``).
        locked_joints: joints to lock at zero. ``None`` locks the gripper joints of known robots;
            pass ``()`` to keep every joint.
        gravity: gravitational acceleration in m/s², pointing along -z (default 9.81).
        damping: D0 as a scalar, a vector of joint coefficients or an (n, n) matrix in
            N·m·s/rad; default: the URDF's ``<dynamics damping>``.
        input_matrix: G0, an invertible (n, n) matrix; default identity.

    Raises:
        URDFError, RobotNotFoundError, UnsupportedJointError, SingularMassMatrixError,
        ModelError, ConfigurationError: with a message saying what is wrong and what to do.
    """
    xml, path, package_dirs, name = _resolve(source)
    origin = name or path or "<xml string>"
    xml, converted = _rewrite(xml, origin)
    full = _build_full(xml, origin)
    if locked_joints is None:
        locked = DEFAULT_LOCKED_JOINTS.get(name, ())
    else:
        if isinstance(locked_joints, str):
            raise ConfigurationError(
                "locked_joints must be a sequence of joint names, not a string"
            )
        locked = tuple(locked_joints)
    ids = _lock_ids(full, locked)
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
    if gravity is not None:
        g = float(gravity)
        if not np.isfinite(g):
            raise ConfigurationError(f"gravity must be finite, got {gravity!r}")
        model.gravity.linear = np.array([0.0, 0.0, -g])
    n = model.nv
    if damping is None:
        D0 = np.diag(np.asarray(model.damping, dtype=np.float64))
    else:
        D0 = as_spd_gain(damping, n, "damping", ConfigurationError, allow_zero=True)
    if input_matrix is None:
        G0 = np.eye(n)
    else:
        G0 = as_matrix(input_matrix, n, "input_matrix")
        if np.linalg.matrix_rank(G0) < n:
            raise ConfigurationError(
                "input_matrix G0 must be invertible (the system is fully actuated)"
            )
    info = LoadInfo(
        source=origin,
        urdf_path=path,
        locked_joints=locked,
        converted_joints=converted,
        urdf_xml=xml,
        package_dirs=tuple(package_dirs),
    )
    robot = PinocchioModel(model, D0, G0, info)
    _check_mass_matrix(robot)
    return robot


def build_visual_model(robot: PinocchioModel) -> pin.GeometryModel:
    """Visual geometry of ``robot`` (its locked joints removed), meshes found via its package
    dirs."""
    info = robot.info
    full = pin.buildModelFromXML(info.urdf_xml)
    try:
        geom = pin.buildGeomFromUrdfString(
            full, info.urdf_xml, pin.GeometryType.VISUAL, package_dirs=list(info.package_dirs)
        )
    except (RuntimeError, ValueError) as exc:
        raise URDFError(f"cannot load the visual meshes of {info.source}: {exc}") from exc
    ids = [full.getJointId(j) for j in info.locked_joints]
    if ids:
        _, geoms = pin.buildReducedModel(full, [geom], ids, pin.neutral(full))
        geom = geoms[0]
    return geom


register_visual_builder(build_visual_model)  # pinocchio_model.py does not import this module
