"""UR5 (6 DOF): sinusoidal tracking with the ISS controller."""

import numpy as np
from _common import track

from isstrack_pin import load_robot

robot = load_robot("ur5")
track(robot, np.array([0.0, -1.2, 1.4, -1.0, -1.57, 0.0]), "ur5")
