"""An MJCF file through MuJoCo's own compiler: the spec, the compiled ``MjModel``, and the
engine model of the library's robot (its locked joints welded) that the MuJoCo plant runs.

Every number the library takes from an MJCF file (defaults and classes resolved, ``angle``
units, ``fromto`` geoms, geom-derived masses and inertias, armature, damping, ranges) is read
from the model MuJoCo compiles (``mujoco.MjSpec.from_file(...).compile()``), so that it is
MuJoCo's by construction. Joints without a name get one here (``<body>_joint<k>``), the same
in the library's model and in the plant's, because both are matched by joint name.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from types import ModuleType
from typing import Any

from ...exceptions import MJCFError

__all__ = ["compile_mjcf", "engine_model", "mujoco_module", "one_line"]


def mujoco_module() -> ModuleType:
    """``mujoco``, or :class:`~isstrack_pin.exceptions.MissingExtraError` naming the
    ``mujoco`` extra (an MJCF robot is read by MuJoCo's compiler)."""
    from ..._extras import require

    return require("mujoco", "mujoco", "loading an MJCF robot")


def one_line(exc: BaseException) -> str:
    """MuJoCo's (multi-line) error message as one line."""
    text = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    return text or type(exc).__name__


def _name_joints(spec: Any) -> None:
    """Give every unnamed joint a unique name ``<body>_joint<k>`` (k counts the body's joints)."""
    taken = {j.name for j in spec.joints if j.name}
    count: dict[str, int] = {}
    for joint in spec.joints:
        body = joint.parent.name or "body"
        k = count.get(body, 0)
        count[body] = k + 1
        if joint.name:
            continue
        name, extra = f"{body}_joint{k}", 0
        while name in taken:
            extra += 1
            name = f"{body}_joint{k}_{extra}"
        joint.name = name
        taken.add(name)


def _spec(path: str | os.PathLike) -> Any:
    mujoco = mujoco_module()
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except (ValueError, RuntimeError) as exc:
        raise MJCFError(f"MuJoCo cannot read the MJCF ({path}): {one_line(exc)}") from exc
    _name_joints(spec)
    return spec


def _compile(spec: Any, path: str | os.PathLike) -> Any:
    try:
        return spec.compile()
    except (ValueError, RuntimeError) as exc:
        raise MJCFError(f"MuJoCo cannot compile the MJCF ({path}): {one_line(exc)}") from exc


def compile_mjcf(path: str | os.PathLike) -> tuple[Any, Any]:
    """(spec, compiled ``MjModel``) of the file, every joint named.

    Raises:
        MissingExtraError: ``mujoco`` is not installed. MJCFError: MuJoCo rejects the file.
    """
    spec = _spec(path)
    return spec, _compile(spec, path)


def _joint_tendons(m: Any, mujoco: ModuleType) -> list[set[int]]:
    """Per tendon, the joints its fixed (joint) wraps use."""
    joint_wrap = int(mujoco.mjtWrap.mjWRAP_JOINT)
    used = []
    for t in range(m.ntendon):
        adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
        used.append(
            {int(m.wrap_objid[w]) for w in range(adr, adr + num) if m.wrap_type[w] == joint_wrap}
        )
    return used


def engine_model(path: str | os.PathLike, keep: Iterable[str]) -> Any:
    """The MuJoCo model the plant of the library's robot runs: the file compiled by MuJoCo
    with every joint not in ``keep`` deleted, which welds its body where the file puts it
    (at ``qpos0``, where the library locks it), and with what referred to deleted joints
    dropped: tendons that use one, actuators on such tendons or joints, joint and tendon
    equalities on them. Sensors and keyframes (sized by the old ``nq``) go too; connect and
    weld equalities stay (the plant disables equalities: the loader refused every one that
    acts on the robot's moving joints).
    """
    mujoco = mujoco_module()
    spec, full = compile_mjcf(path)
    keep = set(keep)
    names = [full.joint(j).name for j in range(full.njnt)]
    gone = {j for j, name in enumerate(names) if name not in keep}
    tendons = _joint_tendons(full, mujoco)
    gone_tendons = {t for t, used in enumerate(tendons) if used & gone}
    joint_trn = {int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT)}
    tendon_trn = int(mujoco.mjtTrn.mjTRN_TENDON)

    def uses_gone(a: int) -> bool:
        kind, target = int(full.actuator_trntype[a]), int(full.actuator_trnid[a, 0])
        return (kind in joint_trn and target in gone) or (
            kind == tendon_trn and target in gone_tendons
        )

    drop_actuators = [a for a in range(full.nu) if uses_gone(a)]
    eq_joint, eq_tendon = int(mujoco.mjtEq.mjEQ_JOINT), int(mujoco.mjtEq.mjEQ_TENDON)
    drop_equalities = []
    for e in range(full.neq):
        objects = {int(full.eq_obj1id[e]), int(full.eq_obj2id[e])} - {-1}
        if (int(full.eq_type[e]) == eq_joint and objects & gone) or (
            int(full.eq_type[e]) == eq_tendon and objects & gone_tendons
        ):
            drop_equalities.append(e)
    for items, drop in (
        (spec.actuators, drop_actuators),
        (spec.equalities, drop_equalities),
        (spec.tendons, sorted(gone_tendons)),
    ):
        elements = list(items)
        for i in drop:
            spec.delete(elements[i])
    for element in [*spec.sensors, *spec.keys]:
        spec.delete(element)
    for joint in list(spec.joints):
        if joint.name not in keep:
            spec.delete(joint)
    return _compile(spec, path)
