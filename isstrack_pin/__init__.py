"""isstrack_pin: position-only ISS trajectory tracking for any URDF or MJCF robot.

Implements the hybrid momentum observer and the kinetic-potential-energy-shaping tracking
controller of "Input-To-State Stable Tracking Control Design for Fully Actuated Mechanical
Systems Using Position Measurements Only" on top of Pinocchio.

The names below are what a user reaches for; everything else lives in its layer's
subpackage (``isstrack_pin.models``, ``.geometry``, ``.control``, ``.plants``,
``.simulation``, ``.studies``, ``.plots``, ``.visualization``) and every error and warning
class in :mod:`isstrack_pin.exceptions`. The names are resolved on first use, so
``import isstrack_pin`` does not import Pinocchio, scipy or an engine until one is needed.
"""

from __future__ import annotations

import importlib
import warnings
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .exceptions import IsstrackError, IsstrackWarning

if TYPE_CHECKING:  # the same names, for type checkers and IDEs
    from .control.baselines.base import BaselineController
    from .control.gains import TrackingGains
    from .control.iss_controller import ISSTrackingController
    from .control.registry import register_controller
    from .geometry.momentum import momentum_geometry
    from .models import PAPER_P
    from .models.base import RobotModel
    from .models.loading import load_robot
    from .models.reparametrize import reparametrize
    from .models.robots import known_robots
    from .plants.base import Plant
    from .plants.model_check import check_model
    from .plants.model_plant import ModelPlant
    from .plants.mujoco_plant import MujocoPlant
    from .plants.pybullet_plant import PyBulletPlant
    from .plants.registry import register_engine
    from .plots.figures import plot_tracking, save_figure
    from .simulation.continuous import simulate
    from .simulation.fixed_step import simulate_fixed_step
    from .simulation.result import SimulationResult
    from .simulation.sample_and_hold import simulate_sampled
    from .studies.comparison import run_comparison
    from .studies.paper import paper_model, run_paper
    from .studies.reference_check import check_reference
    from .trajectories import (
        CallablePath,
        CallableTrajectory,
        CirclePath,
        LinePath,
        PaperTrajectory,
        PathSlowing,
        PosePath,
        QuinticTrajectory,
        SinusoidTrajectory,
        SplineTrajectory,
        TaskSpaceTrajectory,
        Trajectory,
        WaypointTrajectory,
    )
    from .trajectories.registry import register_trajectory_kind
    from .visualization.playback import export_html

#: public name → the module that defines it (imported on first access)
_PUBLIC: dict[str, str] = {
    "load_robot": "models.loading",
    "known_robots": "models.robots",
    "reparametrize": "models.reparametrize",
    "PAPER_P": "models",
    "RobotModel": "models.base",
    "momentum_geometry": "geometry.momentum",
    "Trajectory": "trajectories",
    "PaperTrajectory": "trajectories",
    "SinusoidTrajectory": "trajectories",
    "QuinticTrajectory": "trajectories",
    "SplineTrajectory": "trajectories",
    "CallableTrajectory": "trajectories",
    "WaypointTrajectory": "trajectories",
    "TaskSpaceTrajectory": "trajectories",
    "CirclePath": "trajectories",
    "LinePath": "trajectories",
    "PosePath": "trajectories",
    "CallablePath": "trajectories",
    "PathSlowing": "trajectories",
    "TrackingGains": "control.gains",
    "ISSTrackingController": "control.iss_controller",
    "ModelPlant": "plants.model_plant",
    "MujocoPlant": "plants.mujoco_plant",
    "PyBulletPlant": "plants.pybullet_plant",
    "check_model": "plants.model_check",
    "simulate": "simulation.continuous",
    "simulate_sampled": "simulation.sample_and_hold",
    "simulate_fixed_step": "simulation.fixed_step",
    "SimulationResult": "simulation.result",
    "paper_model": "studies.paper",
    "run_paper": "studies.paper",
    "run_comparison": "studies.comparison",
    "check_reference": "studies.reference_check",
    # extending the library: a baseline, an engine, a trajectory kind
    "BaselineController": "control.baselines.base",
    "register_controller": "control.registry",
    "Plant": "plants.base",
    "register_engine": "plants.registry",
    "register_trajectory_kind": "trajectories.registry",
    # figures and the browser view (extras plot and viz)
    "plot_tracking": "plots.figures",
    "save_figure": "plots.figures",
    "export_html": "visualization.playback",
}

#: names that were at the top level before 0.2, with their home now: still resolved, with a
#: DeprecationWarning (see CHANGELOG.md)
_MOVED: dict[str, str] = {
    **{
        name: "exceptions"
        for name in (
            "ConfigurationError",
            "ControllerError",
            "DefaultLockWarning",
            "InertialError",
            "ModelError",
            "RobotNotFoundError",
            "SimulationError",
            "SimulationInterrupted",
            "SingularMassMatrixError",
            "SlowSimulationWarning",
            "TooManyJumpsError",
            "TrajectoryError",
            "TrajectoryLimitWarning",
            "UnsupportedJointError",
            "URDFError",
        )
    },
    "ModelTerms": "models",
    "PaperArm": "models",
    "PinocchioModel": "models",
    "ReparametrizedModel": "models",
    "MomentumGeometry": "geometry.momentum",
}

#: the layers, importable as attributes too (``isstrack_pin.plots`` after ``import isstrack_pin``)
_SUBPACKAGES = (
    "cli", "control", "exceptions", "geometry", "kernels", "models", "plants", "plots",
    "simulation", "studies", "trajectories", "visualization",
)  # fmt: skip

__all__ = [
    "PAPER_P",
    "BaselineController",
    "CallablePath",
    "CallableTrajectory",
    "CirclePath",
    "ISSTrackingController",
    "IsstrackError",
    "IsstrackWarning",
    "LinePath",
    "ModelPlant",
    "MujocoPlant",
    "PaperTrajectory",
    "PathSlowing",
    "Plant",
    "PosePath",
    "PyBulletPlant",
    "QuinticTrajectory",
    "RobotModel",
    "SimulationResult",
    "SinusoidTrajectory",
    "SplineTrajectory",
    "TaskSpaceTrajectory",
    "TrackingGains",
    "Trajectory",
    "WaypointTrajectory",
    "__version__",
    "check_model",
    "check_reference",
    "export_html",
    "known_robots",
    "load_robot",
    "momentum_geometry",
    "paper_model",
    "plot_tracking",
    "register_controller",
    "register_engine",
    "register_trajectory_kind",
    "reparametrize",
    "run_comparison",
    "run_paper",
    "save_figure",
    "simulate",
    "simulate_fixed_step",
    "simulate_sampled",
]


def __getattr__(name: str) -> Any:
    """Import a public name's module on first access (PEP 562); forward moved names."""
    if name in _PUBLIC:
        value = getattr(importlib.import_module(f".{_PUBLIC[name]}", __name__), name)
        globals()[name] = value  # later accesses skip this function
        return value
    if name in _SUBPACKAGES:
        return importlib.import_module(f".{name}", __name__)
    if name in _MOVED:
        home = f"{__name__}.{_MOVED[name]}"
        warnings.warn(
            f"isstrack_pin.{name} moved: import it from {home}", DeprecationWarning, stacklevel=2
        )
        return getattr(importlib.import_module(home), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
