"""The tutorials' practice scene: things to move with the user study's start, and no goal."""

import numpy as np

from controllers.policies import POINT_DOWN, ScriptedArm
from scenes import SCENE_NAMES, make_scene
from scenes.task import USER_STUDY_NOISE

PAPER_SCENES = ("banana", "cereal", "cabinet", "rotation", "translation")


def test_practice_comes_after_the_papers_five_scenes():
    assert (*PAPER_SCENES, "practice") == SCENE_NAMES


def test_it_starts_as_the_user_study_tasks_do():
    scene = make_scene("practice")
    assert scene.task.start_noise == USER_STUDY_NOISE
    assert scene.gripper_start_command == 0.0, "the gripper starts open, holding nothing"


def test_the_instruction_says_it_is_free_practice():
    instruction = make_scene("practice").instruction
    assert instruction.startswith("Free practice")
    assert "Continue" in instruction


def test_a_block_can_be_picked_up_and_nothing_is_ever_a_success():
    """A top-down grasp lifts the red block: progress counts it lifted, the task stays
    unsolved at every stage (and so a free trial ends only when the participant goes on)."""
    scene = make_scene("practice")
    scene.reset(seed=0, noise=False)
    block = scene.model.body("block_red").id
    x, y, rest_z = scene.data.xpos[block]
    arm = ScriptedArm(scene)
    statuses = [scene.observe()]
    for pinch_z in (0.25, rest_z + 0.005):
        arm.move_to(np.array([x, y, pinch_z]), POINT_DOWN)
        statuses.append(scene.observe())
    arm.grip(1.0)
    arm.move_to(np.array([x, y, 0.25]), POINT_DOWN)
    lifted = scene.observe()
    assert scene.data.xpos[block][2] > rest_z + 0.1
    assert lifted.progress["props_lifted"] == 1
    assert lifted.progress["pinch_height_m"] > 0.1
    arm.grip(0.0)
    arm.wait(1.0)
    dropped = scene.observe()
    assert dropped.progress["props_lifted"] == 0
    assert not any(status.success for status in [*statuses, lifted, dropped])


def test_at_rest_nothing_is_lifted():
    scene = make_scene("practice")
    for seed in range(5):
        scene.reset(seed)
        assert scene.observe().progress["props_lifted"] == 0
