"""Loading an MJCF robot: MuJoCo compiles the file, the robot tree is found, checked and built
as a :class:`~isstrack_pin.models.pinocchio_model.PinocchioModel`, its default locks announced
(what is supported, locked and refused: :mod:`isstrack_pin.models.mjcf`)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pinocchio as pin
from numpy.typing import ArrayLike

from ...exceptions import ConfigurationError, DefaultLockWarning, ModelError
from ..default_locks import DefaultLocks
from ..dynamics_parameters import damping_and_input, set_gravity
from ..joint_locks import lock_ids
from ..mass_matrix_check import check_mass_matrix
from ..pinocchio_model import LoadInfo, PinocchioModel
from .build import build_model
from .checks import (
    default_locks,
    gravity_of,
    joint_parameters,
    refuse_unsupported,
    warn_ignored,
)
from .robot import MjcfRobot, couplings, find_robot, lock_configuration
from .spec import compile_mjcf, mujoco_module

__all__ = ["is_mjcf", "load_mjcf"]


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


def _reduce(full: pin.Model, robot: MjcfRobot, locked: tuple[str, ...]) -> pin.Model:
    ids = lock_ids(full, locked)
    return pin.buildReducedModel(full, ids, lock_configuration(robot)) if ids else full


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
    lock_at = dict(zip(names, lock_configuration(robot), strict=True))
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
    check_mass_matrix(model_)
    return model_
