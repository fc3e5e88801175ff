"""A user's function of t as a trajectory, and :func:`as_trajectory`, which accepts a
:class:`~.base.Trajectory` or such a function wherever a reference is given."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .._validation import Vector, as_positive, as_vector
from ..exceptions import TrajectoryError
from .base import Trajectory, TrajectorySample

__all__ = ["CallableTrajectory", "as_trajectory"]


class CallableTrajectory(Trajectory):
    """A user function of t returning ``(q_d, q̇_d, q̈_d)``, or ``q_d`` alone.

    When the function returns q_d alone, q̇_d and q̈_d are central finite differences with
    step ``h`` (s); supply the derivatives for exact feed-forward.
    """

    def __init__(self, func: Callable[[float], object], n: int, h: float = 1e-4):
        self.func = func
        self.n = int(n)
        self.h = as_positive(h, "h", TrajectoryError)

    def _q(self, t: float) -> Vector:
        out: Any = self.func(t)
        if isinstance(out, tuple):
            out = out[0]
        return as_vector(out, self.n, "q_d(t)", TrajectoryError)

    def evaluate(self, t: float) -> TrajectorySample:
        out = self.func(t)
        if isinstance(out, tuple) and len(out) == 3:
            return tuple(
                as_vector(o, self.n, name, TrajectoryError)
                for o, name in zip(out, ("q_d", "qd_dot", "qd_ddot"), strict=True)
            )  # type: ignore[return-value]
        q = self._q(t)
        qp, qm = self._q(t + self.h), self._q(t - self.h)
        return q, (qp - qm) / (2 * self.h), (qp - 2 * q + qm) / self.h**2


def as_trajectory(obj: Trajectory | Callable[[float], object], n: int) -> Trajectory:
    """``obj`` as a :class:`Trajectory` of dimension ``n`` (wrapping plain callables)."""
    traj = obj if isinstance(obj, Trajectory) else None
    if traj is None:
        if not callable(obj):
            raise TrajectoryError(
                f"a trajectory must be a Trajectory or a callable of t, got {type(obj).__name__}"
            )
        traj = CallableTrajectory(obj, n)
    if traj.n != n:
        raise TrajectoryError(f"the trajectory has dimension {traj.n} but the robot has {n} joints")
    q, qd, qdd = traj.evaluate(0.0)
    for name, val in (("q_d(0)", q), ("qd_dot(0)", qd), ("qd_ddot(0)", qdd)):
        as_vector(val, n, name, TrajectoryError)
    return traj
