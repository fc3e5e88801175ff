"""The library's exception hierarchy: every error it raises on bad input is an
:class:`IsstrackError`."""

from __future__ import annotations

__all__ = [
    "ConfigurationError",
    "ControllerError",
    "IsstrackError",
    "IsstrackWarning",
    "ModelError",
    "RobotNotFoundError",
    "SimulationError",
    "SimulationInterrupted",
    "SingularMassMatrixError",
    "SlowSimulationWarning",
    "TooManyJumpsError",
    "TrajectoryError",
    "TrajectoryLimitWarning",
    "URDFError",
    "UnsupportedJointError",
]


class IsstrackError(Exception):
    """Base class of every error raised by isstrack_pin."""


class ModelError(IsstrackError):
    """A robot model cannot be built or used (bad URDF, singular inertia, ...)."""


class URDFError(ModelError):
    """A URDF source is missing, unreadable or malformed."""


class RobotNotFoundError(ModelError):
    """A robot name is neither a file nor a known example-robot-data robot."""


class UnsupportedJointError(ModelError):
    """The URDF has a joint the paper's class of systems excludes (floating, planar, ...)."""


class SingularMassMatrixError(ModelError):
    """M(q) is not uniformly positive definite (eq 2), e.g. a branch without mass."""


class ConfigurationError(IsstrackError, ValueError):
    """A configuration, vector or matrix argument has the wrong shape or non-finite entries."""


class TrajectoryError(IsstrackError, ValueError):
    """A reference trajectory is malformed (shape, non-finite values, bad waypoints)."""


class ControllerError(IsstrackError, ValueError):
    """Controller or observer parameters are invalid (non-positive gains, wrong shapes)."""


class SimulationError(IsstrackError):
    """The closed-loop simulation failed (solver failure, non-finite state)."""


class SimulationInterrupted(SimulationError):  # noqa: N818 - the name is the contract
    """The user interrupted a simulation (Ctrl-C); ``partial`` holds what was computed."""

    def __init__(self, message: str, partial: object | None = None) -> None:
        super().__init__(message)
        self.partial = partial


class TooManyJumpsError(SimulationError):
    """The observer jumped more often than the allowed maximum."""


class TrajectoryLimitWarning(UserWarning):
    """A reference trajectory leaves a joint's position limits."""


class IsstrackWarning(UserWarning):
    """Base class of isstrack_pin's warnings."""


class SlowSimulationWarning(IsstrackWarning):
    """The observer's stiffness (φλ_max(T)) will make an explicit solver take very many steps."""
