"""The URDF another physics engine is built from: the controller's own URDF, dynamics only.

The text is the library's rewritten URDF (:attr:`LoadInfo.urdf_xml`, continuous joints already
unbounded revolute ones). For the engine it is changed so that it describes exactly the rigid
bodies the library integrates: visual and collision geometry removed (dynamics do not depend
on it, and no mesh file is needed), locked joints made ``fixed`` (they are locked at 0, the
neutral configuration :func:`pinocchio.buildReducedModel` uses), and every moving joint
unlimited (``revolute`` → ``continuous``, prismatic limits wide open) because the library's
equations (1) have no joint-limit forces.
"""

from __future__ import annotations

from xml.etree import ElementTree

import numpy as np

from ..exceptions import ConfigurationError, ModelError
from ..models.pinocchio_model import PinocchioModel

__all__ = ["dynamics_urdf", "require_urdf", "validated_damping"]


def validated_damping(model: PinocchioModel) -> np.ndarray:
    """The diagonal of D₀ (N·m·s/rad), shape (n,); engines only have per-joint damping.

    Raises:
        ModelError: D₀ has off-diagonal terms.
    """
    D0 = np.asarray(model.damping_matrix(np.zeros(model.nv)), dtype=np.float64)
    off = D0 - np.diag(np.diag(D0))
    if np.any(np.abs(off) > 1e-12 * max(1.0, float(np.abs(D0).max()))):
        raise ModelError(
            "the model's damping D0 is not diagonal: physics engines have per-joint damping "
            "only. Use a diagonal D0 (a vector of joint coefficients) for an engine plant."
        )
    return np.diag(D0).copy()


def require_urdf(model: PinocchioModel) -> str:
    """The URDF text the model was built from.

    Raises:
        ConfigurationError: the model was not made by :func:`~isstrack_pin.load_robot`.
    """
    info = getattr(model, "info", None)
    xml = getattr(info, "urdf_xml", "") if info is not None else ""
    if isinstance(model, PinocchioModel) and not xml and model.info.mjcf_path:
        raise ConfigurationError(
            f"{model.info.source} is an MJCF robot: this engine plant needs a URDF robot "
            "(MujocoPlant takes MJCF robots)"
        )
    if not isinstance(model, PinocchioModel) or not xml:
        raise ConfigurationError(
            "an engine plant is built from the URDF of a model made by load_robot(); "
            f"got {type(model).__name__} without URDF text"
        )
    return xml


def _add_zero_inertial(link: ElementTree.Element) -> None:
    inertial = ElementTree.SubElement(link, "inertial")
    ElementTree.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ElementTree.SubElement(inertial, "mass", value="0")
    ElementTree.SubElement(
        inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0"
    )


def _static_links(root: ElementTree.Element, locked: set[str]) -> set[str]:
    """Links welded to the world (the root and what hangs off it by fixed or locked joints):
    their inertia cannot enter M(q) or ∇V(q)."""
    children: dict[str, list[tuple[str, bool]]] = {}
    child_links = set()
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        rigid = joint.get("type") == "fixed" or joint.get("name", "") in locked
        children.setdefault(parent.get("link", ""), []).append((child.get("link", ""), rigid))
        child_links.add(child.get("link", ""))
    stack = [link.get("name", "") for link in root.findall("link")]
    stack = [name for name in stack if name not in child_links]
    static: set[str] = set()
    while stack:
        name = stack.pop()
        static.add(name)
        stack.extend(c for c, rigid in children.get(name, []) if rigid and c not in static)
    return static


def dynamics_urdf(
    model: PinocchioModel,
    damping: np.ndarray | None = None,
    mujoco_compiler: dict[str, str] | None = None,
    strip_static_inertia: bool = True,
) -> str:
    """The model's URDF reduced to its dynamics, as XML text.

    Args:
        model: a :class:`PinocchioModel` from :func:`~isstrack_pin.load_robot`.
        damping: per-joint damping written into ``<dynamics damping>`` (shape (n,), in the
            order of ``model.joint_names``); friction is written as 0. Default: leave as is.
        mujoco_compiler: attributes of a ``<mujoco><compiler/></mujoco>`` block added inside
            ``<robot>`` (MuJoCo reads it; other URDF readers ignore it).
        strip_static_inertia: drop the ``<inertial>`` of links welded to the world (MuJoCo
            validates it). If False, links without ``<inertial>`` get an explicit massless one
            (PyBullet would give them a default mass of 1 kg, Pinocchio gives them none).
    """
    root = ElementTree.fromstring(require_urdf(model))
    locked = set(model.info.locked_joints)
    moving = {name: i for i, name in enumerate(model.joint_names)}
    static = _static_links(root, locked) if strip_static_inertia else set()
    for link in root.findall("link"):
        tags = ("visual", "collision", "inertial") if link.get("name") in static else ()
        for tag in ("visual", "collision", *tags):
            for el in link.findall(tag):
                link.remove(el)
        if not strip_static_inertia and link.find("inertial") is None:
            _add_zero_inertial(link)
    for joint in root.findall("joint"):
        name = joint.get("name", "")
        jtype = joint.get("type", "")
        if name in locked:
            joint.set("type", "fixed")
            for tag in ("limit", "dynamics", "mimic", "axis", "calibration", "safety_controller"):
                for el in joint.findall(tag):
                    joint.remove(el)
            continue
        if jtype == "revolute":
            joint.set("type", "continuous")
        if jtype in ("revolute", "prismatic"):
            limit = joint.find("limit")
            if limit is None:
                limit = ElementTree.SubElement(joint, "limit", effort="0", velocity="0")
            if jtype == "prismatic":
                limit.set("lower", "-1e4")
                limit.set("upper", "1e4")
            else:
                limit.attrib.pop("lower", None)
                limit.attrib.pop("upper", None)
        if damping is not None and name in moving:
            for el in joint.findall("dynamics"):
                joint.remove(el)
            ElementTree.SubElement(
                joint, "dynamics", damping=repr(float(damping[moving[name]])), friction="0"
            )
    for el in root.findall("mujoco"):
        root.remove(el)
    if mujoco_compiler is not None:
        block = ElementTree.Element("mujoco")
        ElementTree.SubElement(block, "compiler", {k: str(v) for k, v in mujoco_compiler.items()})
        root.insert(0, block)
    ElementTree.indent(root)  # one element per line: PyBullet's reader fails on very long lines
    return ElementTree.tostring(root, encoding="unicode")
