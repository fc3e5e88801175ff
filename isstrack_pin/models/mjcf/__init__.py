"""MJCF (MuJoCo XML) robots through MuJoCo's own compiler, with the URDF path's guarantees.

:func:`~isstrack_pin.load_robot` dispatches here when the file's root element is
``<mujoco>``; it needs the ``mujoco`` extra (without it: ``MissingExtraError`` naming it).
MuJoCo compiles the file (:mod:`.mjcf_spec`) and the library's Pinocchio model is built from
the compiled ``MjModel`` (:mod:`.mjcf_pinocchio`), so that everything MuJoCo derives is
MuJoCo's by construction, not re-parsed.

**Supported**, as MuJoCo compiles it: ``<default>`` classes and ``childclass``, ``angle``
units, ``fromto`` geoms, geom-derived masses and inertias (mesh-only geoms too), explicit
``<inertial>``\\ s, ``settotalmass`` and the other compiler options; hinge and slide joints
with their ``ref`` (q is MuJoCo's ``qpos``), ``range`` only where MuJoCo limits the joint
(unlimited: ±inf), ``armature`` and ``damping`` (plus gear² × the rotor ``armature`` and
``damping`` of an actuator on that joint), several joints in one body (one coordinate each),
bodies without joints (welded to their parent), ``<option gravity>`` (zero when the file
disables gravity); effort limits (``torque_limits="urdf"``) from a joint's
``actuatorfrcrange``, else from its actuator's ``forcerange`` × gear.

**Locked by default** (:mod:`.default_locks`, a :class:`~isstrack_pin.exceptions.DefaultLockWarning`
names them; ``default_locks=False`` keeps them): gripper-like joints (names, short-stroke end
slides) and hand joints coupled by ``<equality>``, tendons or springs. A locked joint is fixed
at ``qpos0``, the pose the file is written in (its ``ref``, 0 unless given): that is where
MuJoCo welds a body whose joint is deleted, which the MuJoCo plant does.

**Refused** with one line: a free or ball joint in the robot; a joint spring
(``stiffness``) on a joint that is not locked (not part of V(q)); an active equality that
couples joints that are not locked, closes a loop (``connect``/``weld``) through them or ties
the robot to another body; a tendon with stiffness, damping or armature on such joints;
nonlinear damping; rotor armature or damping on a multi-joint transmission; a file MuJoCo
rejects; no joint at all.

**Ignored** with one :class:`~.mjcf_checks.MJCFWarning` line each: other moving body trees
(objects, targets: the robot is the first fixed-base tree with a joint), friction loss
(named per joint), gravity compensation (``gravcomp``; the model has the full gravity),
fluid forces, and the file's actuators: the input u is the generalised joint force with
G0 = I unless ``input_matrix`` is given, whatever the file's gear, gains or servos. A file
whose actuators do not drive every joint (acrobot, cartpole) says so in one line: the
library's model is fully actuated (eq (1) needs G0 invertible). Inactive equalities,
sensors, cameras, lights, contacts and joint limits' softness play no part.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ...exceptions import ConfigurationError, DefaultLockWarning, ModelError
from ..default_locks import DefaultLocks
from ..dynamics_parameters import damping_and_input, set_gravity
from ..pinocchio_model import LoadInfo, PinocchioModel
from .build import build_model
from .checks import (
    MJCFWarning,
    default_locks,
    gravity_of,
    joint_parameters,
    refuse_unsupported,
    warn_ignored,
)
from .robot import MjcfRobot, couplings, find_robot
from .spec import MJCFError, compile_mjcf, mujoco_module

__all__ = [
    "MJCFError",
    "MJCFWarning",
    "build_visual_model_mjcf",
    "is_mjcf",
    "load_mjcf",
    "robot_geometry",
]


def is_mjcf(xml: str) -> bool:
    """True if the XML text's root element is ``<mujoco>``."""
    head = xml.lstrip()
    if head.startswith("<?xml"):
        head = head[head.find("?>") + 2 :].lstrip()
    while head.startswith("<!--"):
        head = head[head.find("-->") + 3 :].lstrip()
    return head.startswith("<mujoco")


def _announce(origin: str, defaults: DefaultLocks, lock_at: dict[str, float]) -> None:
    """The one-line notice of the default locks."""
    parts = []
    if defaults.gripper:
        parts.append(f"the gripper-like joint(s) {', '.join(defaults.gripper)}")
    if defaults.coupled:
        parts.append(
            f"the hand joint(s) {', '.join(defaults.coupled)} (coupled by equalities, tendons "
            "or springs)"
        )
    nonzero = any(lock_at[j] != 0.0 for j in defaults.all)
    where = "at their pose in the file (qpos0)" if nonzero else "at zero"
    warnings.warn(
        f"{Path(origin).name}: locked {' and '.join(parts)} {where} (default_locks=False "
        "keeps them)",
        DefaultLockWarning,
        stacklevel=4,
    )


def robot_geometry(
    path: str | os.PathLike, locked: tuple[str, ...]
) -> tuple[pin.Model, pin.GeometryModel, MjcfRobot]:
    """(the robot's full Pinocchio model, its visual geometry on it, the robot) as
    :func:`load_mjcf` builds them, without its checks: for the visual model of a robot it
    has loaded (:mod:`.mjcf_visual`)."""
    from .visual import geometry_model

    mujoco = mujoco_module()
    spec, m = compile_mjcf(path)
    robot = find_robot(m, mujoco, str(path))
    moving = {j for j in robot.joints if robot.joint_name(j) not in locked}
    params = joint_parameters(robot, mujoco, moving, str(path))
    full, where = build_model(
        robot, mujoco, params.armature, params.damping, params.effort, gravity_of(robot, mujoco)
    )
    return full, geometry_model(spec, m, mujoco, robot.bodies, where), robot


def _lock_configuration(robot: MjcfRobot) -> np.ndarray:
    """qpos0 of the robot's joints (Pinocchio order = MuJoCo order)."""
    m = robot.m
    return np.array([m.qpos0[m.jnt_qposadr[j]] for j in robot.joints], dtype=np.float64)


def _reduce(full: pin.Model, robot: MjcfRobot, locked: tuple[str, ...]) -> pin.Model:
    from ..loading import _lock_ids

    ids = _lock_ids(full, locked)
    return pin.buildReducedModel(full, ids, _lock_configuration(robot)) if ids else full


def load_mjcf(
    path: str | os.PathLike,
    *,
    locked_joints: tuple[str, ...] = (),
    gravity: float | None = None,
    damping: ArrayLike | None = None,
    input_matrix: ArrayLike | None = None,
    default_locks_on: bool = True,
) -> PinocchioModel:
    """A fixed-base :class:`PinocchioModel` from an MJCF file (see the module docstring).

    Args: as :func:`~isstrack_pin.load_robot`; ``gravity`` (m/s², along −z) overrides the
    file's ``<option gravity>``; ``default_locks_on`` is ``load_robot``'s ``default_locks``.

    Raises:
        MissingExtraError: ``mujoco`` is not installed.
        MJCFError, UnsupportedJointError, ModelError, ConfigurationError.
    """
    from ..loading import _check_mass_matrix

    if isinstance(locked_joints, str):
        raise ConfigurationError("locked_joints must be a sequence of joint names, not a string")
    mujoco = mujoco_module()
    file = Path(path).resolve()
    origin = str(file)
    _, m = compile_mjcf(file)
    robot = find_robot(m, mujoco, origin)
    found = couplings(robot, mujoco, origin)
    names = tuple(robot.joint_name(j) for j in robot.joints)
    defaults = (
        default_locks(robot, mujoco, found) if default_locks_on else DefaultLocks(movable=names)
    )
    auto = defaults.all
    lock_at = dict(zip(names, _lock_configuration(robot), strict=True))
    if auto:
        _announce(origin, defaults, lock_at)
    locked = auto + tuple(j for j in dict.fromkeys(locked_joints) if j not in auto)
    for name in locked:
        if name not in names:
            raise ModelError(
                f"cannot lock joint {name!r}: no such joint. Joints are: {', '.join(names)}"
            )
    moving = {j for j in robot.joints if robot.joint_name(j) not in locked}
    refuse_unsupported(robot, mujoco, found, moving, origin)
    params = joint_parameters(robot, mujoco, moving, origin)
    full, _ = build_model(
        robot, mujoco, params.armature, params.damping, params.effort, gravity_of(robot, mujoco)
    )
    if not moving:
        raise ModelError(f"the robot ({origin}) has no movable joint left")
    warn_ignored(robot, mujoco, found, moving, origin)
    model = _reduce(full, robot, locked)
    set_gravity(model, gravity)
    D0, G0 = damping_and_input(model, damping, input_matrix)
    info = LoadInfo(
        source=origin,
        urdf_path=None,
        locked_joints=locked,
        default_locked_joints=auto,
        package_dirs=(str(file.parent),),
        mjcf_path=origin,
    )
    model_ = PinocchioModel(model, D0, G0, info)
    _check_mass_matrix(model_)
    return model_


def build_visual_model_mjcf(robot: PinocchioModel) -> pin.GeometryModel:
    """The geometry of an MJCF robot as MuJoCo compiles it (its locked joints removed): see
    :mod:`.mjcf_visual`."""
    from .visual import visual_model

    return visual_model(robot)
