"""Which joints of an unknown URDF or MJCF file :func:`~isstrack_pin.load_robot` locks by default.

A robot file nobody described to the library often ends in a gripper (pybullet_data's Panda,
the xArm gripper, MuJoCo Menagerie's arms with their hands, ...): its joints are not part of
the arm whose trajectory is tracked, and a sine of 0.3 rad tears a 4 cm finger off the hand.
These joints are locked:

* gripper-like joints: a joint whose name matches ``finger``, ``gripper``, ``hand`` or
  ``jaw``; a joint hanging off a link (an MJCF body) with such a name; a prismatic joint with
  a stroke of at most :data:`SHORT_STROKE` m at the end of the chain; and every movable joint
  below one of these. If every movable joint is gripper-like (the robot *is* a gripper), none
  is;
* URDF mimic joints (``<mimic>``): in the URDF they follow another joint, but Pinocchio's
  parser (as used here) would make them independent coordinates;
* MJCF hand joints: joints coupled across branches of the tree (fingers moved together) by
  an ``<equality>`` (a joint or tendon coupling, a ``connect``/``weld`` loop) or a tendon,
  below an arm joint that no such coupling involves, and every joint below them (springs in
  the fingers included). Such couplings are not part of eq (1); on the arm itself (a real
  closed chain, a spring on an arm joint) the MJCF loader refuses them instead
  (:mod:`~isstrack_pin.models.mjcf`).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # only the parsed URDF's type: yourdfpy is imported where a URDF is parsed
    import yourdfpy

__all__ = [
    "GRIPPER_WORDS",
    "SHORT_STROKE",
    "DefaultLocks",
    "JointNode",
    "coupled_hand_joints",
    "find_default_locks",
    "gripper_like_joints",
]

#: Names of gripper-like joints and links.
GRIPPER_WORDS = re.compile(r"finger|gripper|hand|jaw", re.IGNORECASE)
#: Largest range (m) of a prismatic joint at the chain's end treated as a finger.
SHORT_STROKE = 0.05

_MOVABLE = {"revolute", "continuous", "prismatic"}


@dataclass(frozen=True)
class DefaultLocks:
    """Joints to lock by default, in file order.

    Attributes:
        gripper: gripper-like joints (see the module docstring).
        mimic: joints with a URDF ``<mimic>`` tag.
        movable: every movable joint of the file (of the MJCF robot).
        coupled: MJCF hand joints coupled by equalities, tendons or springs.
    """

    gripper: tuple[str, ...] = ()
    mimic: tuple[str, ...] = ()
    movable: tuple[str, ...] = ()
    coupled: tuple[str, ...] = ()

    @property
    def all(self) -> tuple[str, ...]:
        """Gripper, mimic and coupled joints, in file order, each once."""
        chosen = set(self.gripper) | set(self.mimic) | set(self.coupled)
        return tuple(j for j in self.movable if j in chosen)


@dataclass(frozen=True)
class JointNode:
    """One movable joint of a kinematic tree, as the default-lock rules see it.

    Attributes:
        name: the joint's name.
        parent: key of the link it hangs off; ``child``: key of the link it moves (the
            parent of the joints below it).
        parent_name: the name of that parent link (for the gripper-word test).
        prismatic: a prismatic (slide) joint.
        stroke: upper − lower limit (m or rad), None when unlimited.
    """

    name: str
    parent: str
    child: str
    parent_name: str
    prismatic: bool
    stroke: float | None


def _children(nodes: Sequence[JointNode]) -> dict[str, list[JointNode]]:
    children: dict[str, list[JointNode]] = {}
    for node in nodes:
        children.setdefault(node.parent, []).append(node)
    return children


def _below(children: dict[str, list[JointNode]], link: str) -> list[str]:
    """Movable joints below ``link`` (depth first)."""
    found, stack = [], [link]
    while stack:
        for node in children.get(stack.pop(), []):
            found.append(node.name)
            stack.append(node.child)
    return found


def gripper_like_joints(nodes: Sequence[JointNode]) -> set[str]:
    """The gripper-like joints of a tree (see the module docstring)."""
    children = _children(nodes)
    gripper: set[str] = set()
    for node in nodes:
        short_end = (
            node.prismatic
            and node.stroke is not None
            and node.stroke <= SHORT_STROKE
            and not _below(children, node.child)
        )
        if GRIPPER_WORDS.search(node.name) or GRIPPER_WORDS.search(node.parent_name) or short_end:
            gripper.add(node.name)
            gripper.update(_below(children, node.child))
    if gripper >= {n.name for n in nodes}:
        return set()
    return gripper


def _ancestors(nodes: Sequence[JointNode]) -> dict[str, list[str]]:
    """Per joint, the movable joints above it (nearest first)."""
    parent_of = {node.child: node for node in nodes}
    above: dict[str, list[str]] = {}
    for node in nodes:
        chain, link = [], node.parent
        while link in parent_of:
            chain.append(parent_of[link].name)
            link = parent_of[link].parent
        above[node.name] = chain
    return above


def coupled_hand_joints(nodes: Sequence[JointNode], groups: Iterable[Iterable[str]]) -> set[str]:
    """The hand joints of a tree, given groups of coupled joints (an equality's or a
    tendon's): a group couples a hand when two of its joints lie on different branches
    (fingers moved together) and none of its joints is above all the others (above the
    branching); its joints that have a joint outside every such group above them (the arm)
    are hand joints, with every joint below them."""
    above = _ancestors(nodes)
    children = _children(nodes)
    by_name = {node.name: node for node in nodes}

    def branches(group: set[str]) -> bool:
        split = any(a not in above[b] and b not in above[a] for a in group for b in group)
        over_all = [a for a in group if all(b == a or a in above[b] for b in group)]
        return split and not over_all

    hand_groups = [g for g in (set(g) & set(by_name) for g in groups) if branches(g)]
    coupled = set().union(*hand_groups) if hand_groups else set()
    hand: set[str] = set()
    for name in coupled:
        if any(a not in coupled for a in above[name]):
            hand.add(name)
            hand.update(_below(children, by_name[name].child))
    return hand


def _urdf_nodes(robot: yourdfpy.Robot) -> list[JointNode]:
    nodes = []
    for j in robot.joints:
        if j.type not in _MOVABLE:
            continue
        limit = j.limit
        stroke = (
            abs(limit.upper - limit.lower)
            if limit is not None and limit.lower is not None and limit.upper is not None
            else None
        )
        nodes.append(JointNode(j.name, j.parent, j.child, j.parent, j.type == "prismatic", stroke))
    return nodes


def find_default_locks(robot: yourdfpy.Robot) -> DefaultLocks:
    """The gripper-like and mimic joints of a parsed URDF.

    If every movable joint looks gripper-like (the robot *is* a gripper), none is reported
    as gripper-like.
    """
    # links joined by fixed joints are one link as far as "below" is concerned: key each
    # link by the top of its fixed cluster
    fixed_parent = {j.child: j.parent for j in robot.joints if j.type not in _MOVABLE}

    def cluster(link: str) -> str:
        seen = set()
        while link in fixed_parent and link not in seen:
            seen.add(link)
            link = fixed_parent[link]
        return link

    nodes = _urdf_nodes(robot)
    merged = [
        JointNode(n.name, cluster(n.parent), n.child, n.parent_name, n.prismatic, n.stroke)
        for n in nodes
    ]
    gripper = gripper_like_joints(merged)
    names = tuple(n.name for n in nodes)
    mimic = tuple(j.name for j in robot.joints if j.type in _MOVABLE and j.mimic is not None)
    return DefaultLocks(gripper=tuple(n for n in names if n in gripper), mimic=mimic, movable=names)
