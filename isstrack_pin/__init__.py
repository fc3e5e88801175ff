"""isstrack_pin: position-only ISS trajectory tracking for any URDF robot.

Implements the hybrid momentum observer and the kinetic-potential-energy-shaping tracking
controller of "Input-To-State Stable Tracking Control Design for Fully Actuated Mechanical
Systems Using Position Measurements Only" on top of Pinocchio.
"""

from ._version import __version__
from .exceptions import (
    ConfigurationError,
    ControllerError,
    DefaultLockWarning,
    InertialError,
    IsstrackError,
    IsstrackWarning,
    ModelError,
    RobotNotFoundError,
    SimulationError,
    SimulationInterrupted,
    SingularMassMatrixError,
    SlowSimulationWarning,
    TooManyJumpsError,
    TrajectoryError,
    TrajectoryLimitWarning,
    UnsupportedJointError,
    URDFError,
)
from .geometry.momentum import MomentumGeometry, momentum_geometry
from .models import (
    PAPER_P,
    ModelTerms,
    PaperArm,
    PinocchioModel,
    ReparametrizedModel,
    RobotModel,
    known_robots,
    load_robot,
    reparametrize,
)

__all__ = [
    "PAPER_P",
    "ConfigurationError",
    "ControllerError",
    "DefaultLockWarning",
    "InertialError",
    "IsstrackError",
    "IsstrackWarning",
    "ModelError",
    "ModelTerms",
    "MomentumGeometry",
    "PaperArm",
    "PinocchioModel",
    "ReparametrizedModel",
    "RobotModel",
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
    "__version__",
    "known_robots",
    "load_robot",
    "momentum_geometry",
    "reparametrize",
]
