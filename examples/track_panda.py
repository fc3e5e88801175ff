"""Franka Panda (7 DOF, fingers locked): sinusoidal tracking with the ISS controller."""

from _common import track

from isstrack_pin import load_robot

robot = load_robot("panda")
center = robot.neutral()
center[3] = -2.0  # elbow bent, away from the joint-4 limit
track(robot, center, "panda")
