"""Locking joints by name: the joint indices :func:`pinocchio.buildReducedModel` removes, with an
error naming the joints there are when a name is wrong (the URDF and MJCF loaders)."""

from __future__ import annotations

import pinocchio as pin

from ..exceptions import ModelError

__all__ = ["lock_ids"]


def lock_ids(model: pin.Model, locked: tuple[str, ...]) -> list[int]:
    """Pinocchio joint ids of the joints ``locked`` of ``model`` (raises :class:`ModelError`
    naming the model's joints when one does not exist)."""
    ids = []
    for name in locked:
        if not model.existJointName(name):
            names = [model.names[i] for i in range(1, model.njoints)]
            raise ModelError(
                f"cannot lock joint {name!r}: no such joint. Joints are: {', '.join(names)}"
            )
        ids.append(model.getJointId(name))
    return ids
