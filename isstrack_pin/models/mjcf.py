"""MJCF (MuJoCo XML) robots through Pinocchio's MJCF parser, with the URDF path's guarantees.

:func:`~isstrack_pin.load_robot` dispatches here when the file's root element is
``<mujoco>``. The robot must have a fixed base (free and ball joints are rejected), every joint
a hinge or slide; joint damping and armature are read from the file (defaults resolved by
Pinocchio), gravity from ``<option gravity>`` (MuJoCo's default 0 0 −9.81 if absent).

Armature: Pinocchio stores it in ``model.armature`` and its CRBA and ABA add it to the diagonal
of M(q), so the library's M(q), ∂M/∂q (unchanged: armature is constant) and the plant's
accelerations all include it, as MuJoCo's ``mj_fullM`` does.

Pinocchio 4.1's parser gives no mass to geoms it classifies as visual (``contype`` and
``conaffinity`` both 0), while MuJoCo derives inertia from every geom. The file is therefore
parsed from a copy in which every geom is a collision geom, which changes nothing MuJoCo
computes; ``isstrack check-model model.xml`` compares the result with MuJoCo's own model.

The robot is the first body tree of ``<worldbody>`` (what Pinocchio's parser reads); other
bodies (objects, targets) are ignored with a warning.

Not supported, with a clear error: free or ball joints in the robot, ``<equality>``
constraints (closed chains, couplings), joint springs (``stiffness``), a nonzero joint
``ref``. Ignored with a warning: ``frictionloss`` (the library's eq (1) has no dry friction).
Actuators (gear, limits) are ignored: the input is the joint torque (G0 = I unless given).
"""

from __future__ import annotations

import os
import tempfile
import warnings
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..exceptions import ConfigurationError, ModelError, UnsupportedJointError, URDFError
from .dynamics_parameters import damping_and_input, set_gravity
from .pinocchio_model import LoadInfo, PinocchioModel

__all__ = ["MJCFError", "is_mjcf", "load_mjcf"]


class MJCFError(URDFError):
    """A malformed or unsupported MJCF file (a :class:`URDFError`: the robot file is bad)."""


def is_mjcf(xml: str) -> bool:
    """True if the XML text's root element is ``<mujoco>``."""
    head = xml.lstrip()
    if head.startswith("<?xml"):
        head = head[head.find("?>") + 2 :].lstrip()
    while head.startswith("<!--"):
        head = head[head.find("-->") + 3 :].lstrip()
    return head.startswith("<mujoco")


def _number(text: str | None) -> float:
    try:
        return float(text) if text is not None else 0.0
    except ValueError:
        return float("nan")


def _check_supported(root: ElementTree.Element, origin: str) -> np.ndarray:
    """Reject what the library cannot represent; return the file's gravity vector (m/s²)."""
    worldbody = root.find("worldbody")
    bodies = worldbody.findall("body") if worldbody is not None else []
    if not bodies:
        raise MJCFError(f"MJCF ({origin}) has no <body> in <worldbody>: no robot")
    robot = bodies[0]  # Pinocchio's parser takes the first body tree as the robot
    if len(bodies) > 1:
        others = ", ".join(b.get("name", "?") for b in bodies[1:])
        warnings.warn(
            f"MJCF ({origin}): the robot is the first body tree of <worldbody> "
            f"({robot.get('name', '?')}); the other bodies ({others}) are ignored",
            UserWarning,
            stacklevel=4,
        )
    joints = list(robot.iter("joint"))
    for default in root.iter("default"):
        joints.extend(default.findall("joint"))
    if robot.find(".//freejoint") is not None or any(j.get("type") == "free" for j in joints):
        raise UnsupportedJointError(
            f"MJCF ({origin}) has a free joint: only fixed-base robots are supported (the "
            "paper's q ∈ ℝⁿ). Remove the <freejoint/> of the root body to fix the base."
        )
    for joint in joints:
        name = joint.get("name", "<default>")
        if joint.get("type") == "ball":
            raise UnsupportedJointError(
                f"MJCF ({origin}) joint {name!r} is a ball joint: only hinge and slide joints "
                "are supported"
            )
        if _number(joint.get("stiffness")) != 0.0:
            raise MJCFError(
                f"MJCF ({origin}) joint {name!r} has a spring (stiffness): joint springs are "
                "not part of the library's potential V(q); remove them"
            )
        if _number(joint.get("ref")) != 0.0:
            raise MJCFError(
                f"MJCF ({origin}) joint {name!r} has ref != 0: only ref = 0 is supported"
            )
        if _number(joint.get("frictionloss")) != 0.0:
            warnings.warn(
                f"MJCF ({origin}) joint {name!r}: frictionloss is ignored (no dry friction in "
                "eq (1))",
                UserWarning,
                stacklevel=4,
            )
    equality = root.find("equality")
    if equality is not None and len(equality):
        raise MJCFError(
            f"MJCF ({origin}) has <equality> constraints (closed chains or joint couplings): "
            "not supported; remove them or lock the coupled joints"
        )
    option = root.find("option")
    gravity = option.get("gravity") if option is not None else None
    g = np.array([0.0, 0.0, -9.81]) if gravity is None else np.array(gravity.split(), float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise MJCFError(f"MJCF ({origin}): <option gravity={gravity!r}> is not three numbers")
    return g


def _parse_copy(root: ElementTree.Element, directory: Path) -> pin.Model:
    """Parse with Pinocchio from a copy in which every geom has mass (see the module doc),
    relative asset paths made absolute so that the copy resolves them as the original."""
    for geom in root.iter("geom"):
        geom.set("contype", "1")
        geom.set("conaffinity", "1")
    compiler = root.find("compiler")
    if compiler is None:
        compiler = ElementTree.SubElement(root, "compiler")
    for key in ("meshdir", "texturedir", "assetdir"):
        compiler.set(key, str((directory / compiler.get(key, "")).resolve()) + os.sep)
    for include in root.iter("include"):
        include.set("file", str((directory / include.get("file", "")).resolve()))
    fd, tmp = tempfile.mkstemp(suffix=".xml")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(ElementTree.tostring(root, encoding="unicode"))
        return pin.buildModelFromMJCF(tmp)
    finally:
        os.unlink(tmp)


def load_mjcf(
    path: str,
    *,
    locked_joints: tuple[str, ...] = (),
    gravity: float | None = None,
    damping: ArrayLike | None = None,
    input_matrix: ArrayLike | None = None,
) -> PinocchioModel:
    """A fixed-base :class:`PinocchioModel` from an MJCF file (see the module docstring).

    Args: as :func:`~isstrack_pin.load_robot`; ``gravity`` (m/s², along −z) overrides the
    file's ``<option gravity>``.

    Raises:
        MJCFError, UnsupportedJointError, ModelError, ConfigurationError.
    """
    from .loading import _check_mass_matrix, _lock_ids

    if isinstance(locked_joints, str):
        raise ConfigurationError("locked_joints must be a sequence of joint names, not a string")
    file = Path(path).resolve()
    origin = str(file)
    try:
        root = ElementTree.parse(file).getroot()
    except (ElementTree.ParseError, OSError) as exc:
        raise MJCFError(f"malformed MJCF ({origin}): {exc}") from exc
    g_file = _check_supported(root, origin)
    try:
        full = _parse_copy(root, file.parent)
    except (RuntimeError, ValueError) as exc:
        reason = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
        raise MJCFError(f"Pinocchio cannot parse the MJCF ({origin}): {reason}") from exc
    if full.nv == 0:
        raise ModelError(f"the robot ({origin}) has no joint")
    if full.nq != full.nv:
        raise UnsupportedJointError(
            f"the robot ({origin}) has joints with nq != nv; only hinge and slide joints"
        )
    ids = _lock_ids(full, tuple(locked_joints))
    model = pin.buildReducedModel(full, ids, pin.neutral(full)) if ids else full
    if model.nv == 0:
        raise ModelError(f"the robot ({origin}) has no movable joint left")
    if gravity is None:
        model.gravity.linear = g_file
    set_gravity(model, gravity)
    D0, G0 = damping_and_input(model, damping, input_matrix)
    info = LoadInfo(
        source=origin,
        urdf_path=None,
        locked_joints=tuple(locked_joints),
        package_dirs=(str(file.parent),),
        mjcf_path=origin,
    )
    robot = PinocchioModel(model, D0, G0, info)
    _check_mass_matrix(robot)
    return robot


def build_visual_model_mjcf(robot: PinocchioModel) -> pin.GeometryModel:
    """The visual geometry of an MJCF robot (its locked joints removed)."""
    path = robot.info.mjcf_path
    full = pin.buildModelFromMJCF(path)
    try:
        geom = pin.buildGeomFromMJCF(full, path, pin.GeometryType.VISUAL)
    except (RuntimeError, ValueError) as exc:
        raise MJCFError(f"cannot load the visual geometry of {path}: {exc}") from exc
    ids = [full.getJointId(j) for j in robot.info.locked_joints]
    if ids:
        _, geoms = pin.buildReducedModel(full, [geom], ids, pin.neutral(full))
        geom = geoms[0]
    return geom
