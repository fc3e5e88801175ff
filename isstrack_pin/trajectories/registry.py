"""The trajectory kinds ``isstrack run --trajectory KIND`` offers, one entry per kind.

An entry names the kind, says in a few words what it is (the CLI's help is built from these
words) and builds the reference from the options the command line gives
(:class:`TrajectoryOptions`: centre configuration, sine amplitude and frequency, quintic goal
offset, final time). A new kind is one function and one :func:`register_trajectory_kind`
call; ``isstrack run``'s ``--trajectory`` choices and help follow.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validation import Vector
from ..exceptions import ConfigurationError
from .base import Trajectory
from .quintic import QuinticTrajectory
from .sinusoid import SinusoidTrajectory

__all__ = [
    "TrajectoryKind",
    "TrajectoryOptions",
    "register_trajectory_kind",
    "trajectory_kind",
    "trajectory_kinds",
    "unregister_trajectory_kind",
]


@dataclass(frozen=True)
class TrajectoryOptions:
    """What the command line gives a kind to build its reference from.

    Attributes:
        center: centre (sine, hold) or start (quintic) configuration, shape (n,) (rad or m).
        amplitude: sine amplitude (rad or m).
        frequency: sine frequency (Hz).
        goal_offset: quintic goal = centre + this offset on every joint (rad or m).
        t_end: final time of the run (s).
    """

    center: Vector
    amplitude: float
    frequency: float
    goal_offset: float
    t_end: float

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.center.shape[0])


@dataclass(frozen=True)
class TrajectoryKind:
    """One kind: its name on the command line, its help words and its builder."""

    name: str
    help: str
    build: Callable[[TrajectoryOptions], Trajectory]


_KINDS: dict[str, TrajectoryKind] = {}


def register_trajectory_kind(
    name: str, build: Callable[[TrajectoryOptions], Trajectory], help: str
) -> TrajectoryKind:
    """Add the kind ``name`` (built by ``build(options)``), after the kinds already there.

    Raises:
        ConfigurationError: ``name`` is empty or taken.
    """
    if not isinstance(name, str) or not name or name != name.strip():
        raise ConfigurationError(f"a trajectory kind needs a non-empty name, got {name!r}")
    if name in _KINDS:
        raise ConfigurationError(f"trajectory kind {name!r} is registered already")
    kind = TrajectoryKind(name, str(help), build)
    _KINDS[name] = kind
    return kind


def unregister_trajectory_kind(name: str) -> TrajectoryKind:
    """Remove the kind ``name`` and return its entry."""
    return _KINDS.pop(trajectory_kind(name).name)


def trajectory_kind(name: str) -> TrajectoryKind:
    """The kind ``name``; a :class:`ConfigurationError` listing the kinds if there is none."""
    try:
        return _KINDS[name]
    except (KeyError, TypeError):
        raise ConfigurationError(
            f"unknown trajectory kind {name!r}; choose from {', '.join(_KINDS)}"
        ) from None


def trajectory_kinds() -> tuple[TrajectoryKind, ...]:
    """The registered kinds, in registration order (the first is ``isstrack run``'s default)."""
    return tuple(_KINDS.values())


# -- the kinds the library brings ------------------------------------------------------------
def _sine(o: TrajectoryOptions) -> Trajectory:
    """q_d,i = c_i + A sin(2πf t + φ_i), phases spread evenly over [0, π]."""
    return SinusoidTrajectory(
        o.center, amplitude=o.amplitude, frequency=o.frequency, phase=np.linspace(0, np.pi, o.n)
    )


def _quintic(o: TrajectoryOptions) -> Trajectory:
    """From c at t = 0 to c + offset at max(t_end/2, 0.5 s), then held."""
    return QuinticTrajectory(o.center, o.center + o.goal_offset, 0.0, max(o.t_end / 2, 0.5))


def _hold(o: TrajectoryOptions) -> Trajectory:
    """q_d = c for all t."""
    return SinusoidTrajectory(o.center, amplitude=0.0)


register_trajectory_kind("sine", _sine, "per-joint sinusoids")
register_trajectory_kind("quintic", _quintic, "rest-to-rest move")
register_trajectory_kind("hold", _hold, "constant")
