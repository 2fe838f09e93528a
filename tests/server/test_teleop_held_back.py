"""The tick says what holds the arm back (the participant's HUD: "held back: pressing
on the apple"), and only then: checked against the contacts themselves and against
how the tool moves, with cartesian driving the banana scene through the physics."""

import numpy as np
import pytest

from controllers import JoystickSample, make_system
from controllers.policies import POINT_DOWN, ScriptedArm
from scenes import make_scene
from scenes.contacts import body_mask, touching
from scenes.robot import FINGER_BODIES
from server.teleop import Teleoperation

DOWN = JoystickSample(twist=-1.0)  # cartesian's translation mode: twist moves along z
UP = JoystickSample(twist=1.0)
RIGHT = JoystickSample(x=1.0)
FORWARD = JoystickSample(y=1.0)


@pytest.fixture
def teleop():
    teleop = Teleoperation(make_scene("banana"), make_system("cartesian", scene="banana"))
    teleop.reset(seed=0, noise=False)
    return teleop


def _drive(teleop, sample, seconds):
    return [teleop.tick(sample) for _ in range(round(seconds / teleop.control_dt_s))]


def test_an_arm_moving_freely_is_never_held_back(teleop):
    ticks = _drive(teleop, RIGHT, 1.0) + _drive(teleop, FORWARD, 1.0)
    travelled = np.linalg.norm(ticks[-1].pinch_pos - ticks[0].pinch_pos)
    assert travelled > 0.1, "it moved at full speed (0.1 m/s), in the air"
    assert [tick.held_back_by for tick in ticks] == [None] * len(ticks)


def test_an_arm_pressed_down_on_the_apple_says_so_and_stops_saying_it_once_it_rises(teleop):
    # Over the apple (scenes/tasks/banana.py puts it there), then down onto it.
    _drive(teleop, RIGHT, 1.0)
    _drive(teleop, FORWARD, 1.0)
    pressed = _drive(teleop, DOWN, 3.5)  # 2.4 s down to it, then pressed on it
    scene = teleop.scene
    apple = body_mask(scene.model, [scene.model.body("apple").id])
    robot = body_mask(scene.model, scene.robot.bodies)
    assert touching(scene.model, scene.data, robot, apple), "the gripper is on the apple"
    last = pressed[-50:]  # half a second, still commanded down
    asked_m = teleop.system.settings.linear_speed_m_s * 0.5
    went_m = last[0].pinch_pos[2] - last[-1].pinch_pos[2]
    assert went_m < asked_m / 2, "it goes down at less than half the speed asked"
    assert {tick.held_back_by for tick in last} == {"the apple"}
    descent = [tick for tick in pressed if tick.pinch_pos[2] > pressed[0].pinch_pos[2] - 0.1]
    assert {tick.held_back_by for tick in descent} == {None}, "not while it went down freely"

    rising = _drive(teleop, UP, 1.0)
    assert rising[-1].pinch_pos[2] > last[-1].pinch_pos[2] + 0.03, "it comes up again"
    assert {tick.held_back_by for tick in rising[10:]} == {None}, "said no more within 0.1 s"


def test_a_held_banana_pushed_onto_the_plate_names_the_plate():
    """What the arm holds is not what holds it back: the banana, held between both
    fingers, pushed down onto the plate it lay on."""
    scene = make_scene("banana")
    scene.reset(seed=0, noise=False)
    arm = ScriptedArm(scene)  # the banana's free end from above (tests/scenes/test_grasp.py)
    arm.move_to(np.array([0.55, -0.22, 0.26]), POINT_DOWN)
    arm.move_to(np.array([0.55, -0.22, 0.142]), POINT_DOWN)
    arm.grip(1.0)
    arm.move_to(np.array([0.55, -0.22, 0.20]), POINT_DOWN)
    teleop = Teleoperation(scene, make_system("cartesian", scene="banana"))
    teleop.system.reset(scene.arm_q, gripper=1.0)
    pushed = _drive(teleop, DOWN, 2.0)
    model, data = scene.model, scene.data
    banana = body_mask(model, [model.body("banana").id])
    for finger in FINGER_BODIES:
        assert touching(model, data, banana, body_mask(model, [model.body(finger).id])), "still held"
    assert {tick.held_back_by for tick in pushed[-50:]} == {"the plate"}
