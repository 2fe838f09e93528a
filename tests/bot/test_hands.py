"""What the simulated participant's hands do with each system's stick moves the tool the
way they mean it to (server/bot/hands.py), measured on the system itself, with physics."""

import numpy as np
import pinocchio as pin
import pytest

from controllers import JoystickSample
from controllers.policies import Observation, Pose, TaskCommand
from server.bot.driver import tool_of
from server.bot.hands import hands_for
from tests.driving import hold, make_teleop, start


def _command(target: Pose) -> TaskCommand:
    return TaskCommand(np.zeros(3), np.zeros(3), 0.0, "move", target)


def _tool(teleop):
    return tool_of(Observation.of(teleop.scene))


def _sample(stick) -> JoystickSample:
    return JoystickSample(x=stick[0], y=stick[1], twist=stick[2])


@pytest.mark.parametrize("system", ["cartesian", "png", "scl"])
def test_translation_goes_toward_a_target(system):
    """A target 6 cm away, off to the right and down: after 0.6 s at what the hands give
    (again each tick), the pinch is nearer, and has moved mostly toward it."""
    teleop = make_teleop(system, scene="banana" if system == "scl" else "rotation")
    start(teleop, seed=2)
    tool = _tool(teleop)
    start_pos, way = tool.pinch, np.array([0.0, -0.05, -0.03])
    goal = start_pos + way
    hands = hands_for(system, teleop.system.modes, "banana")
    hands.entered(teleop.system.mode, tool)
    command = _command(Pose(goal, tool.rot))
    for _ in range(60):
        tool = _tool(teleop)
        hold(teleop, _sample(hands.stick(teleop.system.mode, command, tool)), 0.01)
    moved = _tool(teleop).pinch - start_pos
    assert np.linalg.norm(goal - _tool(teleop).pinch) < np.linalg.norm(way) - 0.01
    if system != "scl":  # SCL's map moves the pinch along its learned directions only
        assert moved @ way / np.linalg.norm(moved) / np.linalg.norm(way) > 0.8


@pytest.mark.parametrize("system", ["cartesian", "png", "png-vel"])
def test_rotation_turns_toward_a_target(system):
    """A target turned 25 degrees about a tilted axis: in rotation mode, after 1.5 s at
    what the hands give, the tool is less than half as far turned from it."""
    teleop = make_teleop(system)
    start(teleop, seed=3)
    teleop.tick(JoystickSample(buttons=frozenset({"mode"})))
    assert teleop.system.mode == "rotation"
    hold(teleop, JoystickSample(), 0.1)
    tool = _tool(teleop)
    axis = np.array([0.3, 0.8, 0.2])
    goal = np.asarray(pin.exp3(np.deg2rad(25.0) * axis / np.linalg.norm(axis))) @ tool.rot
    hands = hands_for(system, teleop.system.modes, "rotation")
    hands.entered("rotation", tool)
    command = _command(Pose(tool.pinch, goal))
    for _ in range(150):
        tool = _tool(teleop)
        hold(teleop, _sample(hands.stick("rotation", command, tool)), 0.01)
    left = np.linalg.norm(pin.log3(goal @ _tool(teleop).rot.T))
    assert left < np.deg2rad(12.5)
