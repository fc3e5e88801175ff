"""UFactory xArm7 (7 DOF, strong joint damping from its URDF): sinusoidal tracking."""

import numpy as np
from _common import track

from isstrack_pin import load_robot

robot = load_robot("xarm7")
track(robot, np.array([0.0, -0.3, 0.0, 0.6, 0.0, 0.9, 0.0]), "xarm7")
