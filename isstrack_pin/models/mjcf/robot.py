"""The robot in a compiled MJCF model: its body tree, its joints, and what couples them.

MuJoCo numbers bodies depth first (a parent before its children) and a body's joints in the
file's order; the robot is the first body tree below ``<worldbody>`` with a joint and no free
joint at its root (the others are objects, targets, props: :attr:`MjcfRobot.ignored`). Trees
without joints are static scenery and play no part in the robot's dynamics.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from ...exceptions import MJCFError, UnsupportedJointError
from ..default_locks import JointNode

__all__ = ["Coupling", "MjcfRobot", "couplings", "find_robot", "joint_nodes", "tendon_joints"]


@dataclass(frozen=True)
class MjcfRobot:
    """The robot's part of a compiled ``MjModel``.

    Attributes:
        m: the compiled model (the whole file).
        bodies: the robot's body ids, MuJoCo order (parents first).
        joints: the robot's joint ids (hinge or slide), MuJoCo order.
        ignored: root-body names of the other body trees that move (objects, targets).
    """

    m: Any
    bodies: tuple[int, ...]
    joints: tuple[int, ...]
    ignored: tuple[str, ...]

    def joint_name(self, j: int) -> str:
        return self.m.joint(int(j)).name

    def body_name(self, b: int) -> str:
        return self.m.body(int(b)).name or f"body {int(b)}"

    def names(self, joints) -> list[str]:
        """Joint names in MuJoCo order."""
        return [self.joint_name(j) for j in sorted(joints)]

    def joints_above(self, body: int) -> set[int]:
        """Every joint that moves ``body`` relative to the world (its own included)."""
        m, found = self.m, set[int]()
        b = int(body)
        while b > 0:
            adr, num = int(m.body_jntadr[b]), int(m.body_jntnum[b])
            found.update(range(adr, adr + num))
            b = int(m.body_parentid[b])
        return found

    def path_joints(self, b1: int, b2: int) -> set[int]:
        """The joints that move body ``b1`` relative to body ``b2`` (0: the world): those on
        the tree path between them."""
        return self.joints_above(b1) ^ self.joints_above(b2)


def find_robot(m: Any, mujoco: ModuleType, origin: str) -> MjcfRobot:
    """The robot of a compiled model (see the module docstring).

    Raises:
        MJCFError: no body moves. UnsupportedJointError: the robot has a free or ball joint.
    """
    free, ball = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)
    roots = [b for b in range(1, m.nbody) if int(m.body_parentid[b]) == 0]
    tree_joints = {
        r: [j for j in range(m.njnt) if int(m.body_rootid[m.jnt_bodyid[j]]) == r] for r in roots
    }
    moving = [r for r in roots if tree_joints[r]]
    if not moving:
        raise MJCFError(f"MJCF ({origin}) has no joint in <worldbody>: no robot to load")
    fixed_base = [r for r in moving if all(int(m.jnt_type[j]) != free for j in tree_joints[r])]
    root = (fixed_base or moving)[0]
    name = m.body(root).name or f"body {root}"
    for j in tree_joints[root]:
        if int(m.jnt_type[j]) == free:
            raise UnsupportedJointError(
                f"MJCF ({origin}): the robot's root body {name!r} has a free joint: only "
                "fixed-base robots are supported (the paper's q ∈ ℝⁿ). Remove its <freejoint/> "
                "to fix the base."
            )
        if int(m.jnt_type[j]) == ball:
            raise UnsupportedJointError(
                f"MJCF ({origin}): joint {m.joint(j).name!r} is a ball joint: only hinge and "
                "slide joints are supported (the paper's q ∈ ℝⁿ)"
            )
    bodies = tuple(b for b in range(1, m.nbody) if int(m.body_rootid[b]) == root)
    ignored = tuple(m.body(r).name or f"body {r}" for r in moving if r != root)
    return MjcfRobot(m, bodies, tuple(tree_joints[root]), ignored)


def joint_nodes(robot: MjcfRobot, mujoco: ModuleType) -> list[JointNode]:
    """The robot's joints as :class:`~.default_locks.JointNode`\\ s: a body with several joints
    is a chain of them (its first joint hangs off the parent body, each next one off the
    previous one), all named after the parent body for the gripper-word test."""
    m, slide = robot.m, int(mujoco.mjtJoint.mjJNT_SLIDE)
    nodes: list[JointNode] = []
    last: dict[int, str] = {0: "world"}  # body → key of the link its children hang off
    for b in robot.bodies:
        parent = int(m.body_parentid[b])
        key = last.get(parent, f"body{parent}")
        parent_name = robot.body_name(parent) if parent else "world"
        adr, num = int(m.body_jntadr[b]), int(m.body_jntnum[b])
        for k, j in enumerate(range(adr, adr + num)):
            child = f"body{b}" if k == num - 1 else f"body{b}#{k}"
            limited = bool(m.jnt_limited[j])
            stroke = float(m.jnt_range[j, 1] - m.jnt_range[j, 0]) if limited else None
            prismatic = int(m.jnt_type[j]) == slide
            nodes.append(JointNode(robot.joint_name(j), key, child, parent_name, prismatic, stroke))
            key = child
        last[b] = key
    return nodes


@dataclass(frozen=True)
class Coupling:
    """Something in the file that couples or loads joints beyond eq (1).

    Attributes:
        kind: ``"equality"``, ``"tendon"`` or ``"spring"``.
        label: how to name it in a message (``"<equality> 'fingers'"``, ...).
        joints: the robot's joints it involves.
        outside: bodies outside the robot it ties the robot to (names).
        passive: for a tendon, its passive forces (``"stiffness"``, ``"damping"``, ...).
        loop: for a ``connect``/``weld`` equality: it closes a kinematic loop.
    """

    kind: str
    label: str
    joints: frozenset[int]
    outside: tuple[str, ...] = ()
    passive: tuple[str, ...] = ()
    loop: bool = False


def tendon_joints(robot: MjcfRobot, mujoco: ModuleType, t: int) -> set[int]:
    """Joints a tendon depends on: its joint wraps, and for a spatial tendon the joints
    between the bodies of consecutive sites and geoms on its path."""
    m = robot.m
    adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
    joint_wrap, site, geom = (int(mujoco.mjtWrap.mjWRAP_JOINT), int(mujoco.mjtWrap.mjWRAP_SITE),
                              int(mujoco.mjtWrap.mjWRAP_SPHERE))  # fmt: skip
    cylinder = int(mujoco.mjtWrap.mjWRAP_CYLINDER)
    found: set[int] = set()
    bodies = []
    for w in range(adr, adr + num):
        kind, obj = int(m.wrap_type[w]), int(m.wrap_objid[w])
        if kind == joint_wrap:
            found.add(obj)
        elif kind == site:
            bodies.append(int(m.site_bodyid[obj]))
        elif kind in (geom, cylinder):
            bodies.append(int(m.geom_bodyid[obj]))
    for a, b in itertools.pairwise(bodies):
        found |= robot.path_joints(a, b)
    return found


def _label(m: Any, kind: str, index: int, tag: str) -> str:
    name = getattr(m, kind)(index).name
    return f"{tag} {name!r}" if name else f"{tag} #{index}"


def couplings(robot: MjcfRobot, mujoco: ModuleType, origin: str) -> list[Coupling]:
    """The robot's active equalities, its tendons, and its joint springs (see
    :class:`Coupling`); equalities that involve neither the robot's joints nor bodies it
    moves are left out."""
    m = robot.m
    in_robot = set(robot.joints)
    robot_bodies = set(robot.bodies)
    found: list[Coupling] = []
    by_tendon = [tendon_joints(robot, mujoco, t) for t in range(m.ntendon)]
    eq = mujoco.mjtEq
    site_obj = int(mujoco.mjtObj.mjOBJ_SITE)
    for e in range(m.neq):
        if not m.eq_active0[e]:
            continue  # off unless a program switches it on: not part of the file's robot
        kind, o1, o2 = int(m.eq_type[e]), int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        label = _label(m, "equality", e, "<equality>")
        if kind == int(eq.mjEQ_JOINT):
            joints = {o1} | ({o2} if o2 >= 0 else set())
            found.append(Coupling("equality", label, frozenset(joints & in_robot)))
        elif kind == int(eq.mjEQ_TENDON):
            joints = by_tendon[o1] | (by_tendon[o2] if o2 >= 0 else set())
            found.append(Coupling("equality", label, frozenset(joints & in_robot)))
        elif kind in (int(eq.mjEQ_CONNECT), int(eq.mjEQ_WELD), int(eq.mjEQ_DISTANCE)):
            if int(m.eq_objtype[e]) == site_obj:
                o1 = int(m.site_bodyid[o1])
                o2 = int(m.site_bodyid[o2]) if o2 >= 0 else 0
            o2 = max(o2, 0)
            joints = robot.path_joints(o1, o2) & in_robot
            outside = tuple(robot.body_name(b) for b in (o1, o2) if b > 0 and b not in robot_bodies)
            if joints or (set((o1, o2)) & robot_bodies):
                found.append(Coupling("equality", label, frozenset(joints), outside, loop=True))
        else:  # flex equalities and whatever MuJoCo adds
            raise MJCFError(
                f"MJCF ({origin}): {label} is a flex equality (type {kind}): only joint, "
                "tendon, connect and weld equalities are understood"
            )
    for t in range(m.ntendon):
        joints = by_tendon[t] & in_robot
        if not joints:
            continue
        passive = [
            word
            for word, value in (
                ("stiffness", m.tendon_stiffness[t]),
                ("damping", m.tendon_damping[t]),
                ("armature", m.tendon_armature[t]),
                ("frictionloss", m.tendon_frictionloss[t]),
            )
            if np.any(np.asarray(value) != 0.0)
        ]
        found.append(
            Coupling("tendon", _label(m, "tendon", t, "tendon"), frozenset(joints),
                     passive=tuple(passive))
        )  # fmt: skip
    for j in robot.joints:
        if m.jnt_stiffness[j] != 0.0 or np.any(m.jnt_stiffnesspoly[j] != 0.0):
            found.append(Coupling("spring", f"joint {robot.joint_name(j)!r}", frozenset({j})))
    return found


def lock_configuration(robot: MjcfRobot) -> np.ndarray:
    """qpos0 of the robot's joints (Pinocchio order = MuJoCo order)."""
    m = robot.m
    return np.array([m.qpos0[m.jnt_qposadr[j]] for j in robot.joints], dtype=np.float64)
