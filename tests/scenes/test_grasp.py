"""Grasps hold, and each pick task can be done, with physics in the loop.

The arm follows scripted straight-line paths (controllers.policies.ScriptedArm)
through its position servo at the control rate, as a control system would drive it.
"""

import numpy as np
import pinocchio as pin
import pytest

from controllers.policies import POINT_DOWN, POINT_FORWARD, ScriptedArm
from scenes import make_scene
from scenes.contacts import body_mask, touching
from scenes.robot import FINGER_TRAVEL_M

HOLD_S = 5.0
HOLD_DRIFT_M = 0.01
"""How far a held object may move relative to the fingers while held still."""


def _held_by_both_fingers(scene, body):
    model, data = scene.model, scene.data
    obj = body_mask(model, [body])
    return all(
        touching(model, data, obj, body_mask(model, [model.body(f).id]))
        for f in ("finger_left", "finger_right")
    )


def _grasp_banana(scene):
    """Top-down grasp of the banana's free end: the apple and orange block its middle."""
    arm = ScriptedArm(scene)
    arm.move_to(np.array([0.55, -0.22, 0.26]), POINT_DOWN)
    arm.move_to(np.array([0.55, -0.22, 0.142]), POINT_DOWN)
    arm.grip(1.0)
    arm.move_to(np.array([0.55, -0.22, 0.30]), POINT_DOWN)
    return arm


def _grasp_cereal_box(scene):
    """Side grasp from the open front of the overhead cabinet, then lift it 4 cm."""
    arm = ScriptedArm(scene)
    arm.move_to(np.array([0.56, -0.25, 0.54]), POINT_FORWARD)
    arm.move_to(np.array([0.68, -0.25, 0.54]), POINT_FORWARD)
    arm.grip(1.0)
    arm.move_to(np.array([0.68, -0.25, 0.58]), POINT_FORWARD)
    return arm


@pytest.mark.parametrize(
    ("name", "body", "grasp"),
    [("banana", "banana", _grasp_banana), ("cereal", "cereal_box", _grasp_cereal_box)],
)
def test_grasp_lift_and_hold_for_five_seconds(name, body, grasp):
    scene = make_scene(name)
    scene.reset(seed=0, noise=False)
    body_id = scene.model.body(body).id
    rest_height = scene.data.xpos[body_id][2]
    arm = grasp(scene)
    offset = scene.data.xpos[body_id] - scene.site_pos(scene.robot.pinch_site)
    arm.wait(HOLD_S)
    assert _held_by_both_fingers(scene, body_id)
    drift = scene.data.xpos[body_id] - scene.site_pos(scene.robot.pinch_site) - offset
    assert np.linalg.norm(drift) < HOLD_DRIFT_M
    assert scene.data.xpos[body_id][2] > rest_height + 0.03


def test_banana_pick_and_place_succeeds():
    scene = make_scene("banana")
    scene.reset(seed=0, noise=False)
    arm = _grasp_banana(scene)
    bowl_x, bowl_y = scene.task.bowl.center_xy
    over_bowl = np.array([bowl_x + 0.07, bowl_y, 0.30])  # the banana's middle over the bowl's
    arm.move_to(over_bowl, POINT_DOWN)
    arm.move_to(over_bowl - [0, 0, 0.11], POINT_DOWN)
    held = scene.observe()
    assert held.progress["banana_in_bowl"]
    assert not held.success, "in the bowl but not released yet"
    arm.grip(0.0)
    arm.move_to(over_bowl, POINT_DOWN)
    arm.wait(1.0)
    assert scene.observe().success


def test_cereal_pick_and_pour_succeeds():
    scene = make_scene("cereal")
    scene.reset(seed=0, noise=False)
    arm = _grasp_cereal_box(scene)
    arm.move_to(np.array([0.50, -0.25, 0.58]), POINT_FORWARD)  # out of the cabinet
    bowl_x, bowl_y = scene.task.bowl.center_xy
    pinch = np.array([bowl_x - 0.04, bowl_y - 0.12, 0.38])  # box beside the bowl, upright
    arm.move_to(pinch, POINT_FORWARD)
    assert scene.observe().progress["particles_in_box"] == 40
    # Roll about the pointing axis so the open top tips over the bowl.
    arm.move_to(pinch, pin.exp3(np.array([-np.deg2rad(130), 0.0, 0.0])) @ POINT_FORWARD)
    arm.wait(2.0)
    status = scene.observe()
    assert status.success
    assert status.progress["particles_spilled"] <= 4


GRIP_N = 40.0
"""The gripper squeezes with 40 N (shared/reference/kinova-gen3.md: a few tens of newtons)."""
OPEN_GAP_M = 0.085
"""The pads' gap when open (the reference's 85 mm opening)."""
OPEN_WITHIN_S = 0.4
"""Measured: fully open (within 0.1 mm) 0.3 s after the command."""


def _finger_gap_m(scene):
    """Each pad slides FINGER_TRAVEL_M from open to touching the other."""
    return 2 * FINGER_TRAVEL_M * (1.0 - scene.gripper_closed_fraction)


def test_the_gripper_opens_fully_after_closing():
    scene = make_scene("banana")
    scene.reset(seed=0, noise=False)
    assert _finger_gap_m(scene) == pytest.approx(OPEN_GAP_M, abs=1e-4)
    arm = ScriptedArm(scene)
    arm.grip(1.0)
    assert _finger_gap_m(scene) < 0.002, "closed on nothing, the pads meet"
    arm.grip(0.0, settle_s=OPEN_WITHIN_S)
    assert _finger_gap_m(scene) == pytest.approx(OPEN_GAP_M, abs=5e-4)


@pytest.mark.parametrize("name", ["banana", "cereal"])
def test_the_grip_is_the_full_force_whatever_the_width(name):
    """On the banana (about 3 cm), on the cereal box and on nothing at all."""
    scene = make_scene(name)
    scene.reset(seed=0, noise=False)
    grasp = _grasp_banana if name == "banana" else _grasp_cereal_box
    grasp(scene)
    gripper = scene.robot.gripper_actuator
    # the tendon carries both fingers' force: twice the grip
    assert scene.data.actuator_force[gripper] == pytest.approx(2 * GRIP_N, rel=1e-6)
    assert scene.gripper_closed_fraction < 0.95, "the object, not the stop, holds the fingers"


def test_a_released_grasp_can_be_tried_again():
    scene = make_scene("banana")
    scene.reset(seed=0, noise=False)
    banana = scene.model.body("banana").id
    rest_position = scene.data.xpos[banana].copy()
    arm = _grasp_banana(scene)
    assert _held_by_both_fingers(scene, banana)
    arm.grip(0.0)  # let go 16 cm above the plate: it falls back
    arm.wait(1.0)
    assert not _held_by_both_fingers(scene, banana)
    assert _finger_gap_m(scene) == pytest.approx(OPEN_GAP_M, abs=5e-4)
    assert scene.data.xpos[banana][2] < rest_position[2] + 0.02, "the banana fell"
    # and again, where it now lies: the same grasp, moved as far as the banana moved
    moved = scene.data.xpos[banana] - rest_position
    assert abs(moved[2]) < 0.005, "it lies flat on the plate again"
    grasp_xy = np.array([0.55, -0.22]) + moved[:2]
    arm.move_to(np.array([*grasp_xy, 0.26]), POINT_DOWN)
    arm.move_to(np.array([*grasp_xy, 0.142]), POINT_DOWN)
    arm.grip(1.0)
    arm.move_to(np.array([*grasp_xy, 0.30]), POINT_DOWN)
    assert _held_by_both_fingers(scene, banana)
    assert scene.data.xpos[banana][2] > rest_position[2] + 0.1
