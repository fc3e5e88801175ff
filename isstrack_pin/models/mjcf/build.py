"""The Pinocchio model of an MJCF robot, built from MuJoCo's compiled ``MjModel``.

The kinematics follow MuJoCo's ``mj_kinematics`` exactly. A body's frame is placed in its
parent's by ``body_pos``/``body_quat``; then each of the body's joints, in order, moves it in
its current frame: a hinge rotates it by qpos − qpos0 about ``jnt_axis`` through the anchor
``jnt_pos``, a slide translates it by qpos − qpos0 along ``jnt_axis``. Written as a product of
rigid transforms, with p the anchor, a the axis and q0 = qpos0 (the joint's ``ref``):

    hinge:  T ← T · Tr(p) · R(a, −q0) · R(a, q) · Tr(−p)
    slide:  T ← T · Tr(−a q0) · Tr(a q)

so each joint becomes one Pinocchio joint (R(a, q) or Tr(a q), Pinocchio's RX/RY/RZ, PX/PY/PZ
for a unit axis along x/y/z, RevoluteUnaligned/PrismaticUnaligned otherwise) placed at
T · Tr(p) · R(a, −q0) (resp. T · Tr(−a q0)) in the previous joint's frame, and the library's
coordinate q is MuJoCo's ``qpos`` itself, ``ref`` included. A body with several joints
becomes a chain of Pinocchio joints with massless bodies between them; the body's inertia
(``body_mass``, ``body_ipos``, ``body_iquat``, ``body_inertia``: MuJoCo's, from its geoms or
its ``<inertial>``) hangs off the last one; a body without joints is welded to the joint
that moves its parent. The limits are ``jnt_range`` where the joint is limited, ±inf
elsewhere; armature and damping are given per joint (:func:`build_model`).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import numpy as np
import pinocchio as pin

from .robot import MjcfRobot

__all__ = ["BodyPlacement", "build_model", "quaternion_se3"]

_ALIGNED = {
    (True, 0): pin.JointModelRX, (True, 1): pin.JointModelRY, (True, 2): pin.JointModelRZ,
    (False, 0): pin.JointModelPX, (False, 1): pin.JointModelPY, (False, 2): pin.JointModelPZ,
}  # fmt: skip


@dataclass(frozen=True)
class BodyPlacement:
    """Where a MuJoCo body sits in the Pinocchio model: the joint that moves it (0: the
    universe), its frame in that joint's frame, and the index of its Pinocchio frame."""

    joint: int
    placement: pin.SE3
    frame: int = 0


def quaternion_se3(quat: np.ndarray, pos: np.ndarray) -> pin.SE3:
    """The rigid transform of a MuJoCo (w, x, y, z) quaternion and a position."""
    w, x, y, z = (float(c) for c in quat)
    R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    return pin.SE3(R, np.asarray(pos, dtype=np.float64).copy())


def _joint_model(axis: np.ndarray, revolute: bool):
    """Pinocchio's joint for a unit axis: RX/RY/RZ (PX/PY/PZ) when it is exactly a
    coordinate axis, else the unaligned joint."""
    for k in range(3):
        if axis[k] == 1.0 and np.count_nonzero(axis) == 1:
            return _ALIGNED[(revolute, k)]()
    unaligned = pin.JointModelRevoluteUnaligned if revolute else pin.JointModelPrismaticUnaligned
    return unaligned(*(float(c) for c in axis))


def build_model(
    robot: MjcfRobot,
    mujoco: ModuleType,
    armature: np.ndarray,
    damping: np.ndarray,
    effort: np.ndarray,
    gravity: np.ndarray,
) -> tuple[pin.Model, dict[int, BodyPlacement]]:
    """The Pinocchio model of every joint of ``robot`` (see the module docstring), and where
    each robot body sits in it.

    Args:
        robot: from :func:`~.robot.find_robot`.
        mujoco: the ``mujoco`` module.
        armature, damping, effort: per robot joint (MuJoCo order), shape (n,): rotor inertia
            (kg·m² or kg), viscous damping (N·m·s/rad or N·s/m), effort limit (0: none).
        gravity: the gravitational acceleration in the world frame, shape (3,), m/s².
    """
    m = robot.m
    hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
    model = pin.Model()
    where: dict[int, BodyPlacement] = {0: BodyPlacement(0, pin.SE3.Identity())}
    index = {j: k for k, j in enumerate(robot.joints)}
    limits_lo, limits_hi = [], []
    taken = set(robot.names(robot.joints))

    def frame_name(name: str, kind: str) -> str:
        """Frame names are unique (Pinocchio looks frames up by name): joint frames have the
        joints' names (as Pinocchio's parsers make them); a body or site named like a joint
        or an earlier frame gets a ``_body``/``_site`` suffix."""
        unique, k = name, 1
        while unique in taken:
            unique, k = f"{name}_{kind}" + (f"{k}" if k > 1 else ""), k + 1
        taken.add(unique)
        return unique

    for b in robot.bodies:
        parent = where[int(m.body_parentid[b])]
        joint = parent.joint
        cursor = parent.placement * quaternion_se3(m.body_quat[b], m.body_pos[b])
        adr, num = int(m.body_jntadr[b]), int(m.body_jntnum[b])
        for j in range(adr, adr + num):
            axis = np.asarray(m.jnt_axis[j], dtype=np.float64)
            q0 = float(m.qpos0[m.jnt_qposadr[j]])
            revolute = int(m.jnt_type[j]) == hinge
            if revolute:
                anchor = pin.SE3(np.eye(3), np.asarray(m.jnt_pos[j], dtype=np.float64).copy())
                offset = pin.SE3(pin.AngleAxis(-q0, axis).toRotationMatrix(), np.zeros(3))
                placement, after = cursor * anchor * offset, anchor.inverse()
            else:
                placement, after = cursor * pin.SE3(np.eye(3), -q0 * axis), pin.SE3.Identity()
            k = index[j]
            limited = bool(m.jnt_limited[j])
            lo, hi = m.jnt_range[j] if limited else (-np.inf, np.inf)
            joint = model.addJoint(
                joint,
                _joint_model(axis, revolute),
                placement,
                robot.joint_name(j),
                np.array([effort[k]]),
                np.array([np.inf]),
                np.array([float(lo)]),
                np.array([float(hi)]),
            )
            model.addJointFrame(joint)
            limits_lo.append(float(lo))
            limits_hi.append(float(hi))
            cursor = after
        R = quaternion_se3(m.body_iquat[b], np.zeros(3)).rotation
        inertia = pin.Inertia(
            float(m.body_mass[b]),
            np.asarray(m.body_ipos[b], dtype=np.float64).copy(),
            R @ np.diag(np.asarray(m.body_inertia[b], dtype=np.float64)) @ R.T,
        )
        model.appendBodyToJoint(joint, inertia, cursor)
        body_frame = frame_name(robot.body_name(b), "body")
        frame = model.addFrame(pin.Frame(body_frame, joint, cursor, pin.FrameType.BODY))
        where[b] = BodyPlacement(joint, cursor, int(frame))
        for s in np.flatnonzero(np.asarray(m.site_bodyid) == b):
            site = cursor * quaternion_se3(m.site_quat[s], m.site_pos[s])
            name = frame_name(m.site(s).name or f"{robot.body_name(b)}_site", "site")
            model.addFrame(pin.Frame(name, joint, site, pin.FrameType.OP_FRAME))
    model.lowerPositionLimit[:] = limits_lo
    model.upperPositionLimit[:] = limits_hi
    model.armature[:] = armature
    model.damping[:] = damping
    model.gravity = pin.Motion(np.asarray(gravity, dtype=np.float64).copy(), np.zeros(3))
    return model, where
