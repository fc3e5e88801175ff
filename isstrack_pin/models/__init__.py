"""Robot models: the interface of eq (1), Pinocchio-backed URDF robots and the paper's arm."""

from .base import ModelTerms, RobotModel, joint_units
from .loading import load_robot
from .paper_arm import PaperArm
from .pinocchio_model import LoadInfo, PinocchioModel
from .reparametrize import ReparametrizedModel, reparametrize
from .robots import known_robots

#: r = Pθ maps the paper's absolute link angles θ to the URDF's relative joint angles r.
PAPER_P = ((1.0, 0.0), (-1.0, 1.0))

__all__ = [
    "PAPER_P",
    "LoadInfo",
    "ModelTerms",
    "PaperArm",
    "PinocchioModel",
    "ReparametrizedModel",
    "RobotModel",
    "joint_units",
    "known_robots",
    "load_robot",
    "reparametrize",
]
