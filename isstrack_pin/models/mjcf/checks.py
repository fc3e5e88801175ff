"""What of an MJCF robot eq (1) represents, what is locked by default, what is refused, and
what is ignored with a warning (see :mod:`~isstrack_pin.models.mjcf` for the list).

Eq (1) has the rigid bodies, gravity, a constant damping D0 and the input G0u. MuJoCo adds
to them joint springs, equality constraints, tendons with passive forces, friction loss,
gravity compensation, fluid forces and actuators; each is either represented (rotor
armature and damping of joint actuators), locked away with the hand it belongs to, refused
with one line, or ignored with one line (:class:`MJCFWarning`).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from ...exceptions import MJCFError, MJCFWarning
from ..default_locks import DefaultLocks, coupled_hand_joints, gripper_like_joints
from .robot import Coupling, MjcfRobot, joint_nodes, tendon_joints

__all__ = [
    "JointParameters",
    "default_locks",
    "gravity_of",
    "joint_parameters",
    "refuse_unsupported",
    "warn_ignored",
]


def _short(origin: str) -> str:
    return Path(origin).name


def _flag(m, mujoco: ModuleType, name: str) -> bool:
    return bool(int(m.opt.disableflags) & int(getattr(mujoco.mjtDisableBit, name)))


def _joint_list(robot: MjcfRobot, joints: Iterable[int]) -> str:
    return ", ".join(robot.names(joints))


def gravity_of(robot: MjcfRobot, mujoco: ModuleType) -> np.ndarray:
    """The file's gravity (``<option gravity>``; zero when its flag disables gravity), m/s²."""
    if _flag(robot.m, mujoco, "mjDSBL_GRAVITY"):
        return np.zeros(3)
    return np.array(robot.m.opt.gravity, dtype=np.float64)


def default_locks(robot: MjcfRobot, mujoco: ModuleType, found: list[Coupling]) -> DefaultLocks:
    """The gripper-like joints and the coupled hand joints of the robot (the rules of
    :mod:`~isstrack_pin.models.default_locks`)."""
    nodes = joint_nodes(robot, mujoco)
    gripper = gripper_like_joints(nodes)
    groups = [
        {robot.joint_name(j) for j in c.joints}
        for c in _active(robot, mujoco, found)
        if c.kind in ("equality", "tendon")
    ]
    hand = coupled_hand_joints(nodes, groups) - gripper
    movable = tuple(robot.joint_name(j) for j in robot.joints)
    return DefaultLocks(
        gripper=tuple(n for n in movable if n in gripper),
        movable=movable,
        coupled=tuple(n for n in movable if n in hand),
    )


def _active(robot: MjcfRobot, mujoco: ModuleType, found: list[Coupling]) -> list[Coupling]:
    """The couplings MuJoCo applies: none of the equalities when the file disables them (or
    all constraints), no springs when it disables springs."""
    m = robot.m
    no_equality = _flag(m, mujoco, "mjDSBL_EQUALITY") or _flag(m, mujoco, "mjDSBL_CONSTRAINT")
    no_spring = _flag(m, mujoco, "mjDSBL_SPRING")
    return [
        c
        for c in found
        if not (c.kind == "equality" and no_equality) and not (c.kind == "spring" and no_spring)
    ]


def refuse_unsupported(
    robot: MjcfRobot, mujoco: ModuleType, found: list[Coupling], moving: set[int], origin: str
) -> None:
    """Raise :class:`MJCFError` for what couples or loads the robot's moving (not locked)
    joints beyond eq (1): springs, equality constraints (couplings, closed chains, ties to
    other bodies), tendons with passive forces, nonlinear damping.

    Args:
        moving: the robot's joints that stay in the model (ids).
    """
    where = f"MJCF ({_short(origin)})"
    lock = "lock them (locked_joints=(...))"
    active = _active(robot, mujoco, found)
    springs = [j for c in active if c.kind == "spring" for j in c.joints & moving]
    if springs:
        raise MJCFError(
            f"{where}: joint(s) {_joint_list(robot, springs)} have a spring (stiffness): joint "
            f"springs are not part of the library's potential V(q); {lock} or remove the springs"
        )
    for c in active:
        joints = c.joints & moving
        if c.kind != "equality" or not joints:
            continue
        names = _joint_list(robot, joints)
        if c.outside:
            what = f"ties the robot to {', '.join(c.outside)} (not part of the robot)"
        elif c.loop:
            what = f"closes a kinematic loop through the arm joint(s) {names}"
        else:
            what = f"couples the arm joint(s) {names}"
        raise MJCFError(
            f"{where}: the {c.label} {what}: eq (1) has no constraints (a real closed chain "
            f"or coupling is not supported); {lock} or remove the equality"
        )
    for c in active:
        passive = [p for p in c.passive if p != "frictionloss"]
        if c.kind == "tendon" and passive and c.joints & moving:
            raise MJCFError(
                f"{where}: the {c.label} adds {' and '.join(passive)} forces to joint(s) "
                f"{_joint_list(robot, c.joints & moving)}: not part of eq (1); {lock} or "
                "remove them from the tendon"
            )
    m = robot.m
    nonlinear = [j for j in moving if np.any(m.dof_dampingpoly[m.jnt_dofadr[j]] != 0.0)]
    if nonlinear:
        raise MJCFError(
            f"{where}: joint(s) {_joint_list(robot, nonlinear)} have nonlinear damping "
            f"(dampingpoly): eq (1) has a constant damping D0; {lock} or remove it"
        )


@dataclass(frozen=True)
class JointParameters:
    """Per robot joint (MuJoCo order), shape (n,) each: armature (the joint's plus gear² ×
    the rotor armature of its joint actuators; kg·m² or kg), damping (likewise, N·m·s/rad or
    N·s/m; zero when the file disables dampers) and effort limit (0: none; N·m or N)."""

    armature: np.ndarray
    damping: np.ndarray
    effort: np.ndarray


def _joint_transmission(m, mujoco: ModuleType, a: int) -> bool:
    joint_trn = (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))
    return int(m.actuator_trntype[a]) in joint_trn


def _actuated_joints(robot: MjcfRobot, mujoco: ModuleType, a: int) -> set[int]:
    """The robot joints actuator ``a`` moves (its joint, its tendon's joints, or the joints
    above the body or site it pushes)."""
    m, trn = robot.m, int(robot.m.actuator_trntype[a])
    target = int(m.actuator_trnid[a, 0])
    if _joint_transmission(m, mujoco, a):
        return {target}
    if trn == int(mujoco.mjtTrn.mjTRN_TENDON):
        return tendon_joints(robot, mujoco, target)
    if trn in (int(mujoco.mjtTrn.mjTRN_SITE), int(mujoco.mjtTrn.mjTRN_SLIDERCRANK)):
        return robot.joints_above(int(m.site_bodyid[target]))
    if trn == int(mujoco.mjtTrn.mjTRN_BODY):
        return robot.joints_above(target)
    return set()


def joint_parameters(
    robot: MjcfRobot, mujoco: ModuleType, moving: set[int], origin: str
) -> JointParameters:
    """Armature, damping and effort limits of the robot's joints (see
    :class:`JointParameters`).

    Raises:
        MJCFError: an actuator that is not on one joint has rotor armature or damping on a
            moving joint (a coupling of several joints, not part of eq (1)), or an actuator
            on a moving joint has nonlinear damping.
    """
    m = robot.m
    index = {j: k for k, j in enumerate(robot.joints)}
    dofs = [int(m.jnt_dofadr[j]) for j in robot.joints]
    armature = np.asarray(m.dof_armature[dofs], dtype=np.float64).copy()
    damping = np.asarray(m.dof_damping[dofs], dtype=np.float64).copy()
    effort = np.zeros(len(dofs))
    for j, k in index.items():
        if m.jnt_actfrclimited[j]:
            lo, hi = (float(x) for x in m.jnt_actfrcrange[j])
            effort[k] = min(abs(lo), abs(hi))
    for a in range(m.nu):
        rotor = float(m.actuator_armature[a]), float(m.actuator_damping[a])
        joints = _actuated_joints(robot, mujoco, a) & set(index)
        if not joints:
            continue
        if np.any(m.actuator_dampingpoly[a] != 0.0) and joints & moving:
            raise MJCFError(
                f"MJCF ({_short(origin)}): actuator {m.actuator(a).name or a!r} has nonlinear "
                "damping (damping with more than one coefficient): eq (1) has a constant "
                "damping D0; remove it"
            )
        if not _joint_transmission(m, mujoco, a):
            if any(rotor) and joints & moving:
                raise MJCFError(
                    f"MJCF ({_short(origin)}): actuator {m.actuator(a).name or a!r} has rotor "
                    "armature or damping on a transmission of several joints: not part of "
                    "eq (1); remove it"
                )
            continue
        k, gear = index[next(iter(joints))], float(m.actuator_gear[a, 0])
        armature[k] += gear * gear * rotor[0]
        damping[k] += gear * gear * rotor[1]
        if effort[k] == 0.0 and m.actuator_forcelimited[a]:
            lo, hi = (float(x) for x in m.actuator_forcerange[a])
            effort[k] = abs(gear) * min(abs(lo), abs(hi))
    if _flag(m, mujoco, "mjDSBL_DAMPER"):
        damping[:] = 0.0
    return JointParameters(armature, damping, effort)


def _warn(message: str) -> None:
    warnings.warn(message, MJCFWarning, stacklevel=5)  # the caller of load_robot


def warn_ignored(
    robot: MjcfRobot, mujoco: ModuleType, found: list[Coupling], moving: set[int], origin: str
) -> None:
    """One :class:`MJCFWarning` line for each thing of the file the model leaves out: other
    moving body trees, friction loss, gravity compensation, fluid forces, joints the file's
    actuators (if it has any) do not drive."""
    m, where = robot.m, f"MJCF ({_short(origin)})"
    if robot.ignored:
        root = robot.body_name(robot.bodies[0])
        _warn(
            f"{where}: the robot is the body tree of {root!r}; the other moving bodies "
            f"({', '.join(robot.ignored)}) are not part of it and are ignored"
        )
    no_friction = _flag(m, mujoco, "mjDSBL_FRICTIONLOSS") or _flag(m, mujoco, "mjDSBL_CONSTRAINT")
    friction = [j for j in moving if m.dof_frictionloss[m.jnt_dofadr[j]] != 0.0]
    friction_tendons = [
        c.label
        for c in found
        if c.kind == "tendon" and "frictionloss" in c.passive and c.joints & moving
    ]
    if (friction or friction_tendons) and not no_friction:
        parts = [f"joint(s) {_joint_list(robot, friction)}"] if friction else []
        parts += friction_tendons
        _warn(
            f"{where}: the friction loss (frictionloss) of {', '.join(parts)} is ignored: "
            "eq (1) has no dry friction"
        )
    bodies = [
        robot.body_name(b)
        for b in robot.bodies
        if m.body_gravcomp[b] != 0.0 and robot.joints_above(b) & moving
    ]
    if bodies:
        _warn(
            f"{where}: the gravity compensation (gravcomp) of {', '.join(bodies)} is not "
            "applied: the model has the full gravity V(q) (the controller compensates it)"
        )
    if m.opt.density > 0.0 or m.opt.viscosity > 0.0:
        _warn(
            f"{where}: the fluid forces (<option density/viscosity>) are ignored: eq (1) has none"
        )
    driven: set[int] = set()
    for a in range(m.nu):
        if np.any(m.actuator_gear[a] != 0.0):
            driven |= _actuated_joints(robot, mujoco, a)
    idle = sorted(moving - driven)
    if idle and m.nu:  # a file without actuators leaves the input to the library
        _warn(
            f"{where}: the file's actuators do not drive joint(s) {_joint_list(robot, idle)}; "
            "the library's input u is a generalised force on every joint (G0 = I: fully "
            "actuated), the file's actuators are not used"
        )
