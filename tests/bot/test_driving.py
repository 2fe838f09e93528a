"""The bot's driving (server/bot/driver.py: a task policy's intent through a system's
stick, with a steady hand) finishes the banana task on the physics directly, with
Cartesian and with both Point and Go variants: the mode switches, the gripper's
presses, Point and Go's aim-then-go with a held banana and its position-controlled
rotation with new homes all have to work for that."""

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


@pytest.mark.parametrize("system", ["cartesian", "png", "png-vel"])
def test_the_bots_driving_puts_the_banana_in_the_bowl(system):
    scene = make_scene("banana")
    teleop = Teleoperation(scene, make_system(system, scene="banana"))
    teleop.reset(seed=1)
    person = Person.steady()
    hands = hands_for(system, teleop.system.modes, "banana")
    driver = Driver(TASK_POLICIES["banana"](), hands, person, Hand(person, np.random.default_rng(1)))
    done, presses = drive_directly(teleop, driver, LIMIT_S)
    assert done, f"not done in {LIMIT_S} s: the policy was at {driver.phase!r}"
    assert presses.count("close") >= 1
    assert presses.count("open") >= 1
    assert teleop.system.mode_switches == presses.count("mode") >= 2  # each press took
