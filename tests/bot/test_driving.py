"""The bot's driving (server/bot/driver.py: a task policy's intent through a system's
stick, with a steady hand) finishes the banana task on the physics directly, with
Cartesian and with both Point and Go variants: the mode switches, the gripper's
presses, Point and Go's aim-then-go with a held banana and its position-controlled
rotation with new homes all have to work for that. Its Point and Go also pours the
cereal and opens the cabinet."""

import numpy as np
import pytest

from controllers import make_system
from controllers.policies import TASK_POLICIES
from scenes import make_scene
from server.bot.driver import Driver, drive_directly
from server.bot.hands import hands_for
from server.bot.human import Hand, Person
from server.teleop import Teleoperation

LIMIT_S = 60.0


def _drive(task: str, system: str, seed: int, limit_s: float) -> tuple[Teleoperation, list[str]]:
    """The bot with a steady hand drives ``task`` with ``system`` on the physics until
    success, which must come within ``limit_s``: the teleoperation, and the presses."""
    scene = make_scene(task)
    teleop = Teleoperation(scene, make_system(system, scene=task))
    teleop.reset(seed=seed)
    person = Person.steady()
    hands = hands_for(system, teleop.system.modes, task)
    driver = Driver(TASK_POLICIES[task](), hands, person, Hand(person, np.random.default_rng(seed)))
    done, presses = drive_directly(teleop, driver, limit_s)
    assert done, f"not done in {limit_s} s: the policy was at {driver.phase!r}"
    return teleop, presses


@pytest.mark.parametrize("system", ["cartesian", "png", "png-vel"])
def test_the_bots_driving_puts_the_banana_in_the_bowl(system):
    teleop, presses = _drive("banana", system, seed=1, limit_s=LIMIT_S)
    assert presses.count("close") >= 1
    assert presses.count("open") >= 1
    assert teleop.system.mode_switches == presses.count("mode") >= 2  # each press took


@pytest.mark.parametrize("task", ["cereal", "cabinet"])
def test_the_bots_point_and_go_pours_the_cereal_and_opens_the_cabinet(task):
    """Both go backward to a goal behind the pinch but ahead of the wrist centre (the
    cereal's withdraw from the cupboard, the door's pull), which the sweep, turning the
    tool about the wrist centre, reaches only when aimed from there (server/bot/hands.py
    ``_aim_error``); the door's pull turns the tool with the door, which the rotation
    mode must take up before the turn grows too large."""
    teleop, presses = _drive(task, "png", seed=0, limit_s=90.0)
    assert teleop.system.mode_switches == presses.count("mode") >= 1
