"""Torque limits: the optional saturation of the controller's sampled output and the sampled
loop's actuator limits."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector
from ..exceptions import ControllerError
from ..models.base import RobotModel

__all__ = ["controller_torque_limits"]


def controller_torque_limits(
    model: RobotModel,
    limits: ArrayLike | str | None,
    error: type[Exception] = ControllerError,
) -> Vector | None:
    """|u| limits, shape (n,) (N·m or N): None, ``"urdf"`` or numbers.

    ``"urdf"`` takes the URDF's ``<limit effort>``; a joint without a positive limit is an
    error (pass numbers then). Used for the controller's output saturation and, with
    ``error=ConfigurationError``, for the actuator limits of the sampled loop.
    """
    if limits is None:
        return None
    n = model.nv
    if isinstance(limits, str):
        if limits != "urdf":
            raise error(f"torque limits must be None, 'urdf' or numbers, got {limits!r}")
        effort = getattr(model, "effort_limits", None)
        if effort is None:
            raise error(
                f"{type(model).__name__} has no URDF effort limits; pass torque limits as numbers"
            )
        lim = np.array(effort, dtype=np.float64)
        bad = [model.joint_names[i] for i in np.flatnonzero(~(np.isfinite(lim) & (lim > 0)))]
        if bad:
            raise error(
                f"the URDF gives no positive effort limit for joint(s) {', '.join(bad)}; "
                "pass torque limits as numbers"
            )
        return lim
    try:
        lim = np.broadcast_to(np.asarray(limits, dtype=np.float64), (n,)).copy()
    except (TypeError, ValueError) as exc:
        raise error(f"torque limits must be {n} positive numbers: {exc}") from exc
    if not np.all(np.isfinite(lim) & (lim > 0)):
        raise error(f"torque limits must be finite and positive, got {limits!r}")
    return lim
