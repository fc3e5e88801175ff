"""The default-lock rules on small trees (the URDF and MJCF loaders' tests use real files)."""

from __future__ import annotations

from isstrack_pin.models.default_locks import (
    JointNode,
    coupled_hand_joints,
    gripper_like_joints,
)


def chain(*names: str, root: str = "base", prismatic: bool = False, stroke=None) -> list:
    """Joints one below the other, hanging off ``root``."""
    nodes, parent = [], root
    for name in names:
        nodes.append(JointNode(name, parent, f"{name}_link", parent, prismatic, stroke))
        parent = f"{name}_link"
    return nodes


ARM = chain("j1", "j2", "j3")
#: two claws on j3's link, each a knuckle with a tip below it
HAND = [
    *chain("left", "left_tip", root="j3_link"),
    *chain("right", "right_tip", root="j3_link"),
]


def test_couplings_across_branches_below_the_arm_are_a_hand():
    nodes = ARM + HAND
    assert coupled_hand_joints(nodes, [{"left", "right"}]) == {
        "left", "left_tip", "right", "right_tip"
    }  # fmt: skip


def test_couplings_along_one_chain_are_not_a_hand():
    """A tendon over hip and knee (pybullet's humanoids), or two slides of one body
    (dm_control's point_mass), couple joints of one chain: nothing is locked."""
    assert coupled_hand_joints(ARM + HAND, [{"j2", "j3"}]) == set()
    assert coupled_hand_joints(chain("x", "y"), [{"x", "y"}]) == set()


def test_a_coupled_hand_with_no_arm_above_is_the_robot():
    """A gripper file on its own: its coupled fingers are all there is, nothing is locked."""
    hand = [*chain("left", "left_tip"), *chain("right", "right_tip")]
    assert coupled_hand_joints(hand, [{"left", "right"}]) == set()


def test_a_coupling_of_an_arm_joint_with_the_fingers_is_not_a_hand():
    """j2 coupled to both claws: j2 is above the branching, so the group is no hand (the MJCF
    loader then refuses the coupling instead of locking half the arm)."""
    assert coupled_hand_joints(ARM + HAND, [{"j2", "left", "right"}]) == set()


def test_a_loop_through_both_branches_is_a_hand():
    """Robotiq-style: a connect loop from the left knuckle's link to the right tip's couples
    four joints on two branches, none above all others."""
    group = {"left", "left_tip", "right", "right_tip"}
    assert coupled_hand_joints(ARM + HAND, [group]) == group


def test_gripper_words_and_short_strokes():
    nodes = (
        ARM
        + chain("finger_a", root="j3_link")
        + chain("slide", root="j3_link", prismatic=True, stroke=0.04)
    )
    assert gripper_like_joints(nodes) == {"finger_a", "slide"}
    long_slide = chain("rail", prismatic=True, stroke=3.6) + chain("pole", root="rail_link")
    assert gripper_like_joints(long_slide) == set()
    assert gripper_like_joints(chain("finger_a", "finger_b")) == set()  # all gripper: none
