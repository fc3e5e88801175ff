"""Your own URDF: pass its path (here the library's 2-link arm, in relative joint angles).

python examples/track_own_urdf.py path/to/robot.urdf [locked_joint ...]

Writes into ``example-output/<robot>/``, ``<robot>`` being the URDF file's name without
``.urdf``. Locked joints add to the default locks (gripper-like and mimic joints).
"""

import sys
from pathlib import Path

from _common import track

from isstrack_pin import load_robot
from isstrack_pin.models.robots import packaged_urdf_dir

path = sys.argv[1] if len(sys.argv) > 1 else str(packaged_urdf_dir() / "two_link_vertical.urdf")
robot = load_robot(path, locked_joints=sys.argv[2:])
print(f"{path}: {robot.nv} DOF, joints {robot.joint_names}")
track(robot, robot.neutral() + 0.3, Path(path).stem)
