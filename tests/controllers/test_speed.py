"""The speed caps, the acceleration ramp and the stop, with physics in the loop.

Speeds are measured as `pointandgo drive` reports them: the pinch's (and the
tool's) displacement over each 10 ms control tick, on the simulated robot.
"""

import numpy as np
import pytest

from controllers import MODES, SYSTEM_NAMES, JoystickSample, system_modes
from scenes.contacts import body_mask, touching
from tests.driving import hold, make_teleop, pinch_speeds, press, stopped_at_a_limit, tool_speeds

LINEAR_CAP_M_S, ANGULAR_CAP_RAD_S = 0.10, 0.6  # the paper's one cap for every system
ACCEL_M_S2 = 1.0  # full speed in 0.1 s
CAP_TOLERANCE = 0.03
"""Issue 8: within 3 % of the cap over every tick. Measured worst: 0.8 % over the
pinch cap and 1.3 % over the angular cap, in 450 random input sequences (the
position servos settling as one motion hands over to another)."""
STILL_M_S = 0.002  # "still": the pinch below 2 mm/s, and staying below


def _run(teleop, script):
    """Start at the scene's seeded start, then each (sample, seconds) of ``script`` in
    turn, the sample's buttons pressed on its first tick only; every tick, the start first."""
    ticks = [teleop.reset(seed=3)]
    for sample, seconds in script:
        ticks.append(teleop.tick(sample))
        held = JoystickSample(x=sample.x, y=sample.y, twist=sample.twist)
        ticks += hold(teleop, held, seconds - teleop.control_dt_s)
    return ticks


MODE = frozenset({"mode"})
MOTIONS = {
    "forward": [(JoystickSample(y=1.0), 1.0)],
    "backward": [(JoystickSample(y=-1.0), 0.6)],
    "up": [(JoystickSample(twist=1.0), 1.0)],
    "down": [(JoystickSample(twist=-1.0), 1.0)],
    "sideways or sweep": [(JoystickSample(x=1.0), 1.0)],
    "all axes": [(JoystickSample(x=-0.7, y=0.7, twist=0.5), 1.0)],
    "reversal": [(JoystickSample(y=1.0), 0.5), (JoystickSample(y=-1.0), 0.5)],
    "vertical reversal": [(JoystickSample(twist=1.0), 0.5), (JoystickSample(twist=-1.0), 0.5)],
    "sweep reversal": [(JoystickSample(x=1.0), 0.5), (JoystickSample(x=-1.0), 0.5)],
    "hand-over": [
        (JoystickSample(y=1.0), 0.5),
        (JoystickSample(x=1.0), 0.5),
        (JoystickSample(twist=1.0), 0.5),
    ],
    "mode switch while moving": [(JoystickSample(y=1.0), 0.5), (JoystickSample(y=1.0, buttons=MODE), 1.0)],
    "rotation pitch": [(JoystickSample(buttons=MODE), 0.01), (JoystickSample(y=1.0), 1.0)],
    "rotation turn reversal": [
        (JoystickSample(buttons=MODE), 0.01),
        (JoystickSample(x=1.0), 0.5),
        (JoystickSample(x=-1.0), 0.5),
    ],
    "rotation twist": [(JoystickSample(buttons=MODE), 0.01), (JoystickSample(twist=1.0), 1.0)],
}


TASK_SPACE_SYSTEMS = [name for name in SYSTEM_NAMES if system_modes(name) == MODES]
"""The systems that command the tool's motion (each axis a direction, twist up and
down, a mode button): SCL's map has none of these, and its caps, ramp and release
are tested with physics in test_scl_system.py."""


@pytest.fixture(scope="module", params=TASK_SPACE_SYSTEMS)
def teleop(request):
    return make_teleop(request.param)


@pytest.mark.parametrize("motion", MOTIONS)
def test_the_caps_hold_on_every_tick(teleop, motion):
    """Issue 8: the servo overshot the cap by 6-15 % as every motion started."""
    ticks = _run(teleop, MOTIONS[motion])
    assert pinch_speeds(ticks).max() <= LINEAR_CAP_M_S * (1 + CAP_TOLERANCE)
    assert tool_speeds(ticks).max() <= ANGULAR_CAP_RAD_S * (1 + CAP_TOLERANCE)


@pytest.mark.parametrize("stick", [{"y": 1.0}, {"twist": -1.0}, {"x": 1.0}], ids=["y", "twist", "x"])
def test_a_step_of_the_stick_ramps_up_in_a_tenth_of_a_second(teleop, stick):
    """A step to full stick: the command grows at 1 m/s^2, and the robot's velocity
    interface reaches each tick's command by the tick's end, so tick k (1-based)
    moves the pinch at 1 m/s^2 x (k - 1/2) x 10 ms on average, then at the cap from
    0.1 s on (the sweep swings the pinch at the cap too). Measured: within 1.3 mm/s
    of that line (the feedback's share); 2 mm/s allowed. Without the ramp the
    first tick alone reaches 50 mm/s."""
    speeds = pinch_speeds(_run(teleop, [(JoystickSample(**stick), 0.5)]))
    ramp = ACCEL_M_S2 * (np.arange(1, 11) - 0.5) * 0.01
    np.testing.assert_allclose(speeds[:10], ramp, atol=0.002)
    assert speeds[10:].min() >= LINEAR_CAP_M_S * (1 - CAP_TOLERANCE)
    assert speeds.max() <= LINEAR_CAP_M_S * (1 + CAP_TOLERANCE)


RELEASES = {
    "forward": [(JoystickSample(y=1.0), 0.5)],
    "up": [(JoystickSample(twist=1.0), 0.5)],
    "sideways or sweep": [(JoystickSample(x=1.0), 0.5)],
    "all axes": [(JoystickSample(x=0.7, y=-0.7, twist=-0.5), 0.5)],
    "rotation": [(JoystickSample(buttons=MODE), 0.01), (JoystickSample(x=0.8, y=0.6), 0.5)],
}


@pytest.mark.parametrize("motion", RELEASES)
def test_a_release_stops_the_pinch_at_once(teleop, motion):
    """Issue 8: Point and Go's sweep coasted 12.6 mm after a release. Required: at
    most 6 mm, and still within 0.10 s (the server's input timeout adds to it).
    The command slows at 3 m/s^2 (1.7 mm from full speed); measured: 1.7 mm and
    still after 0.04 s in every system and mode. Allowed: 2.5 mm, 0.06 s.
    (Point and Go's rotation goes home on a release, about the fingertips.)"""
    ticks = _run(teleop, [*RELEASES[motion], (JoystickSample(), 0.5)])
    released = ticks[-51:]  # the last tick with the stick held, then 0.5 s released
    travel = np.linalg.norm([tick.pinch_pos - released[0].pinch_pos for tick in released], axis=1)
    assert travel.max() <= 0.0025
    moving = np.flatnonzero(pinch_speeds(released) >= STILL_M_S)
    still_after_s = 0.0 if moving.size == 0 else (moving[-1] + 1) * 0.01
    assert still_after_s <= 0.06


def test_out_of_a_joint_limit_at_full_speed_at_once(teleop):
    """Issue 17: backing into joint 4's limit from the start pose (about 9 cm), then
    pushing forward, the pinch crawled at 0.02 m/s: the reference had run a leash
    ahead into the limit and its saturated pull fought the stick. Now the
    reference waits with the blocked arm, and full speed is back after the ramp
    (the backward command stops in 33 ms, the forward one takes 0.1 s). Measured:
    within 0.3 % of the cap from 0.2 s on; the issue allows 5 %."""
    first = teleop.reset(seed=0, noise=False)
    into = hold(teleop, JoystickSample(y=-1.0), 2.0)
    assert stopped_at_a_limit(into[-20:]), "the arm is held at a joint limit"
    assert np.linalg.norm(into[-1].pinch_pos - into[-20].pinch_pos) < 0.001, "and blocked there"
    assert np.linalg.norm(into[-1].pinch_pos - first.pinch_pos) > 0.05
    out = hold(teleop, JoystickSample(y=1.0), 2.0)
    speeds = pinch_speeds([into[-1], *out])
    assert speeds[15:].min() >= LINEAR_CAP_M_S * 0.95
    assert speeds[15:].max() <= LINEAR_CAP_M_S * (1 + CAP_TOLERANCE)


def test_out_of_a_contact_at_full_speed(teleop):
    """Pushed down onto the table, the reference waits a leash (2 cm) below the
    fingertips and the servo targets lead the blocked joints. Pulled up, the arm
    crawled at 0.02 m/s for good: the saturated pull toward the reference fought
    the stick. Now the reference starts again from the arm once the stick leads
    away, and the servos let go of their lead. Measured: 96.5 % of the cap after
    0.25 s (leaving the table takes 0.2 s), 99.2 % from 0.4 s on, where 95 % is
    required (the issue's 5 %)."""
    scene = teleop.scene
    teleop.reset(seed=0, noise=False)
    robot = body_mask(scene.model, scene.robot.bodies)
    pressed = hold(teleop, JoystickSample(twist=-1.0), 5.0)
    assert touching(scene.model, scene.data, robot, ~robot), "down on the table"
    assert np.linalg.norm(pressed[-1].pinch_pos - pressed[-50].pinch_pos) < 0.003, "and blocked there"
    out = hold(teleop, JoystickSample(twist=1.0), 1.0)
    speeds = pinch_speeds([pressed[-1], *out])
    assert speeds[40:].min() >= LINEAR_CAP_M_S * 0.95
    assert speeds.max() <= LINEAR_CAP_M_S * (1 + CAP_TOLERANCE)


def test_the_reference_waits_at_the_limit(teleop):
    """Held into the limit, the reference stays within a few millimetres of the
    pinch (it used to sit a leash, 2 cm, ahead of it)."""
    teleop.reset(seed=0, noise=False)
    hold(teleop, JoystickSample(y=-1.0), 2.0)
    press(teleop, "open")  # one more tick, stick released: nothing is commanded
    gap = np.linalg.norm(teleop.system.reference.pos - teleop.system.status().pinch_pos)
    assert gap < 0.002
