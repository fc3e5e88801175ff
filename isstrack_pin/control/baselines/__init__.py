"""Position-feedback tracking controllers the paper compares against in section 5.4, for any
:class:`~isstrack_pin.models.base.RobotModel` and any n, plus a velocity oracle.

Every class is a :class:`~isstrack_pin.control.interface.PositionFeedbackController` (inputs t and
the measured q, a continuous filter state, output u); only :class:`VelocityOracleController`
also receives the true velocity, through the simulators' explicit ``oracle_velocity`` opt-in.
"""

from .base import BaselineController, gain, inertia_scale
from .dirty_derivative_11 import PAPER_GAINS_11, DirtyDerivativeController
from .filtered_17 import PAPER_GAINS_17, FilteredQuantityController
from .finite_time_18 import PAPER_GAINS_18, FiniteTimeController, signed_power
from .oracle import VelocityOracleController
from .sliding_mode_19 import PAPER_GAINS_19, SlidingModeController

__all__ = [
    "PAPER_GAINS_11",
    "PAPER_GAINS_17",
    "PAPER_GAINS_18",
    "PAPER_GAINS_19",
    "BaselineController",
    "DirtyDerivativeController",
    "FilteredQuantityController",
    "FiniteTimeController",
    "SlidingModeController",
    "VelocityOracleController",
    "gain",
    "inertia_scale",
    "signed_power",
]
