"""Which joints of an unknown URDF :func:`~isstrack_pin.load_robot` locks by default.

A URDF nobody described to the library often ends in a gripper (pybullet_data's Panda, the
xArm gripper, ...): its joints are not part of the arm whose trajectory is tracked, and a
sine of 0.3 rad tears a 4 cm finger off the hand. Two kinds of joints are locked at zero:

* gripper-like joints: a joint whose name matches ``finger``, ``gripper``, ``hand`` or
  ``jaw``; a joint hanging off a link with such a name; a prismatic joint with a stroke of
  at most :data:`SHORT_STROKE` m at the end of the chain; and every movable joint below one
  of these;
* mimic joints (``<mimic>``): in the URDF they follow another joint, but Pinocchio's parser
  (as used here) would make them independent coordinates.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import yourdfpy

__all__ = ["GRIPPER_WORDS", "SHORT_STROKE", "DefaultLocks", "find_default_locks"]

#: Names of gripper-like joints and links.
GRIPPER_WORDS = re.compile(r"finger|gripper|hand|jaw", re.IGNORECASE)
#: Largest range (m) of a prismatic joint at the chain's end treated as a finger.
SHORT_STROKE = 0.05

_MOVABLE = {"revolute", "continuous", "prismatic"}


@dataclass(frozen=True)
class DefaultLocks:
    """Joints to lock by default, in URDF order.

    Attributes:
        gripper: gripper-like joints (see the module docstring).
        mimic: joints with a ``<mimic>`` tag.
        movable: every movable joint of the URDF.
    """

    gripper: tuple[str, ...] = ()
    mimic: tuple[str, ...] = ()
    movable: tuple[str, ...] = ()

    @property
    def all(self) -> tuple[str, ...]:
        """Gripper and mimic joints, in URDF order, each once."""
        chosen = set(self.gripper) | set(self.mimic)
        return tuple(j for j in self.movable if j in chosen)


def _subtree_joints(robot: yourdfpy.Robot, link: str) -> list[str]:
    """Movable joints below ``link`` (depth first)."""
    children: dict[str, list] = {}
    for j in robot.joints:
        children.setdefault(j.parent, []).append(j)
    found, stack = [], [link]
    while stack:
        for j in children.get(stack.pop(), []):
            if j.type in _MOVABLE:
                found.append(j.name)
            stack.append(j.child)
    return found


def _is_short_stroke_end(robot: yourdfpy.Robot, joint) -> bool:
    limit = joint.limit
    if joint.type != "prismatic" or limit is None:
        return False
    if limit.lower is None or limit.upper is None:
        return False
    return abs(limit.upper - limit.lower) <= SHORT_STROKE and not _subtree_joints(
        robot, joint.child
    )


def find_default_locks(robot: yourdfpy.Robot) -> DefaultLocks:
    """The gripper-like and mimic joints of a parsed URDF.

    If every movable joint looks gripper-like (the robot *is* a gripper), none is reported
    as gripper-like.
    """
    movable = [j for j in robot.joints if j.type in _MOVABLE]
    gripper: set[str] = set()
    for j in movable:
        if (
            GRIPPER_WORDS.search(j.name)
            or GRIPPER_WORDS.search(j.parent)
            or _is_short_stroke_end(robot, j)
        ):
            gripper.add(j.name)
            gripper.update(_subtree_joints(robot, j.child))
    names = tuple(j.name for j in movable)
    if gripper >= set(names):
        gripper = set()
    mimic = tuple(j.name for j in movable if j.mimic is not None)
    return DefaultLocks(gripper=tuple(n for n in names if n in gripper), mimic=mimic, movable=names)
