"""The library's exception hierarchy: every error it raises on bad input is an
:class:`IsstrackError`."""

from __future__ import annotations

from typing import Any

__all__ = [
    "CLIError",
    "CompilingKernelsWarning",
    "ConfigurationError",
    "ControllerError",
    "DefaultLockWarning",
    "InertialError",
    "IsstrackError",
    "IsstrackWarning",
    "MJCFError",
    "MJCFWarning",
    "MissingExtraError",
    "ModelError",
    "PlantIntegrationWarning",
    "ReferenceWarning",
    "RobotNotFoundError",
    "SampledLoopHealthWarning",
    "SampledLoopStiffnessWarning",
    "SampledPeriodTooLongError",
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


class MissingExtraError(IsstrackError, ImportError):
    """An optional package (an extra: ``mujoco``, ``pybullet``, ``plot``, ...) is not installed;
    the message names the ``pip install "isstrack_pin[extra]"`` that brings it."""


class ModelError(IsstrackError):
    """A robot model cannot be built or used (bad URDF, singular inertia, ...)."""


class URDFError(ModelError):
    """A URDF source is missing, unreadable or malformed."""


class InertialError(URDFError):
    """A URDF link's ``<inertial>`` is not finite numbers, or no rigid body has it (negative
    mass, inertia not positive semi-definite or breaking the triangle inequality, inertia
    without mass); see :mod:`isstrack_pin.models.inertials`."""


class MJCFError(URDFError):
    """A malformed or unsupported MJCF file (a :class:`URDFError`: the robot file is bad)."""


class RobotNotFoundError(ModelError):
    """A robot name is neither a file nor a known example-robot-data robot."""


class UnsupportedJointError(ModelError):
    """The URDF has a joint the paper's class of systems excludes (floating, planar, ...)."""


class SingularMassMatrixError(ModelError):
    """M(q) is not uniformly positive definite (eq 2), e.g. a branch without mass."""


class ConfigurationError(IsstrackError, ValueError):
    """A configuration, vector or matrix argument has the wrong shape or non-finite entries."""


class CLIError(IsstrackError):
    """A bad command-line value (printed as one ``isstrack CMD: error:`` line, exit code 2)."""


class TrajectoryError(IsstrackError, ValueError):
    """A reference trajectory is malformed (shape, non-finite values, bad waypoints)."""


class ControllerError(IsstrackError, ValueError):
    """Controller or observer parameters are invalid (non-positive gains, wrong shapes)."""


class SampledPeriodTooLongError(ControllerError):
    """The sampled loop diverged because the sample period is too long for κ on this model."""


class SimulationError(IsstrackError):
    """The closed-loop simulation failed (solver failure, non-finite state)."""


class TooManyJumpsError(SimulationError):
    """The observer jumped more often than the allowed maximum."""


class SimulationInterrupted(SimulationError):  # noqa: N818 (name agreed with simulate)
    """The simulation was stopped (Ctrl-C); ``partial`` holds what was computed so far.

    Attributes:
        partial: a :class:`~isstrack_pin.simulation.result.SimulationResult` of the samples
            up to the interruption, with ``meta["partial"] = True``, or ``None`` if nothing was
            kept (typed ``Any``: this module sits below the simulation layer).
    """

    def __init__(self, message: str = "simulation interrupted", partial: Any = None) -> None:
        super().__init__(message)
        self.partial = partial


class IsstrackWarning(UserWarning):
    """Base class of every warning issued by isstrack_pin (the CLI prints them as one line)."""


class CompilingKernelsWarning(IsstrackWarning):
    """numba is about to compile the library's kernels (no machine code for them in the disk
    cache: the first use after installing or upgrading); the message gives the expected
    duration and the cache directory (:mod:`isstrack_pin.kernels.cache`)."""


class TrajectoryLimitWarning(IsstrackWarning):
    """A reference trajectory leaves a joint's position limits."""


class ReferenceWarning(IsstrackWarning):
    """The reference breaks a limit of the robot (position, velocity, torque) or is too fast
    for the sample period (``isstrack run``; ``isstrack check-reference`` lists where)."""


class DefaultLockWarning(IsstrackWarning):
    """``load_robot`` locked joints on its own (gripper-like or mimic joints), or kept mimic
    joints as independent coordinates because default locks were turned off."""


class MJCFWarning(IsstrackWarning):
    """Part of an MJCF file that eq (1) does not represent is ignored (the CLI prints one
    ``isstrack: warning:`` line)."""


class SlowSimulationWarning(IsstrackWarning):
    """The observer's stiffness (φλ_max(T)) will make an explicit solver take very many steps."""


class PlantIntegrationWarning(IsstrackWarning):
    """A plant whose integrator treats the joint damping explicitly is stepped too coarsely
    for it: h_plant·λ_max(M⁻¹D0) passes the integrator's real-axis limit, so the plant's own
    numbers are wrong whatever the controller does (PyBullet may even hide it by clamping
    joint speeds)."""


class SampledLoopHealthWarning(IsstrackWarning):
    """The sampled loop does not resolve the robot's motion: the measured q stays far from
    the q the controller predicted one period earlier (``ctrl.last.prediction_gap``), at a
    whole-loop stiffness near its limit; the warning names the period, the rate needed and
    the gain responsible."""


class SampledLoopStiffnessWarning(IsstrackWarning):
    """The sampled-loop stiffness h·(φλ_max(T) + λ_max(D)) of :meth:`ISSTrackingController.step
    <isstrack_pin.control.iss_controller.ISSTrackingController.step>` passed its threshold: the
    sample period is long for κ on this model."""
