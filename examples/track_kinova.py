"""Kinova Jaco (6 DOF; its three continuous joints become unbounded revolute joints)."""

from _common import track

from isstrack_pin import load_robot

robot = load_robot("kinova")
print("continuous joints converted:", robot.info.converted_joints)
track(robot, robot.neutral(), "kinova")
