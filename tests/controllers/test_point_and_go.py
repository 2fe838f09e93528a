"""Point and Go, with physics in the loop, against the paper's Methods.

Every property is checked on the robot as simulated (MuJoCo, position servos,
contacts) from many start poses: the command must be tracked, not only computed.
"""

import itertools

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from controllers import JoystickSample
from controllers.frames import frame2_axes, level_theta_align
from controllers.policies import POINT_DOWN, POINT_FORWARD, ScriptedArm
from tests.driving import (
    angle_deg,
    at_a_speed_limit,
    expected_travel_m,
    hold,
    hold_in_free_space,
    make_teleop,
    press,
    start,
    stopped_at_a_limit,
    z_axis,
)

ALPHA_DEG = 45.0
LINEAR_M_S = 0.10
ANGULAR_RAD_S = 0.6

seeds = st.integers(0, 2**31 - 1)
offsets = st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7).map(np.array)
tilts = st.floats(0.4, 1.0) | st.floats(-1.0, -0.4)


@pytest.fixture(scope="module")
def png():
    return make_teleop("png")


@pytest.fixture(scope="module")
def png_vel():
    return make_teleop("png-vel")


def _x2_tilt_deg(tick):
    return float(np.degrees(np.arcsin(np.clip(tick.x2[2], -1.0, 1.0))))


TRAVEL_RTOL = 0.02
"""Travel against expected_travel_m: measured within 0.35 % over 40 random starts
free of the joint limits and speed limits (z3 left unnormalised was 6 % short at
a 20 degree pitch)."""
OFF_PATH_M = 0.0005
"""Drift off the commanded line: measured at most 0.07 mm over 40 random starts."""
X2_TILT_DEG = 0.5
"""x2 kept level by joint 7 while translating: measured at most 0.01 degrees."""


@given(seed=seeds, offset=offsets, y=st.floats(0.4, 1.0))
@example(seed=0, offset=np.array([0, 0, 0, 0, 0, 1.0, 0]), y=1.0)  # pitched 20 degrees further down
def test_forward_travels_along_z3_without_drift(png, seed, offset, y):
    first = start(png, seed, offset)
    ticks = hold_in_free_space(png, JoystickSample(y=y), 1.5)
    moved = ticks[-1].pinch_pos - first.pinch_pos
    along = moved @ first.z3
    # travels where the gripper points, at the commanded speed (or slower: stopped
    # short at a joint limit, or slowed where a joint reaches its speed limit)
    expected = expected_travel_m(y * LINEAR_M_S, 1.5)
    if stopped_at_a_limit(ticks) or at_a_speed_limit(ticks, png.control_dt_s):
        assert 0.01 < along < expected * (1 + TRAVEL_RTOL)
    else:
        assert along == pytest.approx(expected, rel=TRAVEL_RTOL)
    off_axis = moved - along * first.z3
    assert np.linalg.norm(off_axis) < OFF_PATH_M, "drift"
    assert angle_deg(z_axis(ticks[-1]), z_axis(first)) < 1.0, "the tool turned"
    assert all(abs(_x2_tilt_deg(t)) < X2_TILT_DEG for t in ticks)


@given(seed=seeds, offset=offsets)
@example(seed=0, offset=np.zeros(7))
def test_backward_into_the_joint_limits_slows_on_the_path(png, seed, offset):
    """From home the arm folds into joint 4's limit within ~10 cm: it must stop on z3."""
    first = start(png, seed, offset)
    ticks = hold_in_free_space(png, JoystickSample(y=-1.0), 3.0)
    moved = ticks[-1].pinch_pos - first.pinch_pos
    along = moved @ first.z3
    assert along < -0.02
    assert abs(moved[2]) < 0.005, "vertical drift"
    assert np.linalg.norm(moved - along * first.z3) < 0.005
    assert angle_deg(z_axis(ticks[-1]), z_axis(first)) < 1.5


@given(seed=seeds, offset=offsets, twist=tilts)
@example(seed=0, offset=np.zeros(7), twist=-1.0)
def test_twist_moves_purely_vertically(png, seed, offset, twist):
    first = start(png, seed, offset)
    ticks = hold_in_free_space(png, JoystickSample(twist=twist), 1.5)
    moved = ticks[-1].pinch_pos - first.pinch_pos
    rise = moved[2] * np.sign(twist)
    expected = expected_travel_m(abs(twist) * LINEAR_M_S, 1.5)
    if stopped_at_a_limit(ticks) or at_a_speed_limit(ticks, png.control_dt_s):
        assert 0.01 < rise < expected * (1 + TRAVEL_RTOL)
    else:
        assert rise == pytest.approx(expected, rel=TRAVEL_RTOL)
    assert np.linalg.norm(moved[:2]) < OFF_PATH_M
    assert angle_deg(z_axis(ticks[-1]), z_axis(first)) < 1.0
    assert all(abs(_x2_tilt_deg(t)) < X2_TILT_DEG for t in ticks)


@given(seed=seeds, offset=offsets, x=tilts)
@example(seed=0, offset=np.zeros(7), x=1.0)
def test_sweep_turns_z3_about_the_wrist_centre(png, seed, offset, x):
    first = start(png, seed, offset)
    ticks = hold_in_free_space(png, JoystickSample(x=x), 1.5)
    last = ticks[-1]
    # measured: the wrist centre within 0.4 mm over 40 random starts
    assert max(np.linalg.norm(t.wrist_center - first.wrist_center) for t in ticks) < 0.001
    # z3 turned about the vertical, clockwise seen from above for a right tilt
    turn = np.degrees(np.arctan2(np.cross(first.z3, last.z3)[2], first.z3 @ last.z3))
    assert -turn * np.sign(x) > 10.0
    # the fingertips swing (the sweep does not hold the end-effector in place) at constant height
    assert np.linalg.norm(last.pinch_pos - first.pinch_pos) > 0.04
    assert abs(last.pinch_pos[2] - first.pinch_pos[2]) < OFF_PATH_M
    assert all(abs(_x2_tilt_deg(t)) < X2_TILT_DEG for t in ticks)


def _expected_goal_axis(first_tick, y, x):
    """z1 after a rotation of home by alpha about x2 (y tilt) and y2 (x tilt), x2 level."""
    rot = np.column_stack([first_tick.x2, np.cross(z_axis(first_tick), first_tick.x2), z_axis(first_tick)])
    x2, y2 = frame2_axes(rot, level_theta_align(rot))
    turn = np.radians(ALPHA_DEG) * (y * x2 - x * y2)
    return pin.exp3(turn) @ z_axis(first_tick)


@given(seed=seeds, offset=offsets, tilt=tilts, axis=st.sampled_from(["x", "y"]))
@example(seed=0, offset=np.zeros(7), tilt=0.8, axis="x")
@example(seed=0, offset=np.zeros(7), tilt=-1.0, axis="y")
def test_position_rotation_follows_the_stick_and_returns_home(png, seed, offset, tilt, axis):
    start(png, seed, offset)
    home = press(png, "mode")
    assert home.mode == "rotation"
    y, x = (tilt, 0.0) if axis == "y" else (0.0, tilt)
    # 4 s: where the turn passes the wrist singularity (joint 6 at 0), joints
    # 5 and 7 reach their speed limits and the tool slows down there.
    held = hold_in_free_space(png, JoystickSample(x=x, y=y), 4.0)
    goal = _expected_goal_axis(home, y, x)
    reached, to_goal = angle_deg(z_axis(held[-1]), z_axis(home)), angle_deg(z_axis(held[-1]), goal)
    # Measured over 30 random starts: on the arc within 0.02 degrees, at the goal
    # within 0.06, the fingertips within 0.6 mm, back home within 0.002 degrees.
    if stopped_at_a_limit(held):
        # stopped short by a joint limit, but on the arc from home toward the goal
        assert reached + to_goal == pytest.approx(ALPHA_DEG * abs(tilt), abs=0.5)
        assert reached > 5.0
    else:
        # settles at alpha x tilt from home, about the right axis
        assert reached == pytest.approx(ALPHA_DEG * abs(tilt), abs=0.5)
        assert to_goal < 0.5
    assert np.linalg.norm(held[-1].pinch_pos - home.pinch_pos) < 0.0015, "rotates about the fingertips"
    released = hold_in_free_space(png, JoystickSample(), 4.0)
    assert angle_deg(z_axis(released[-1]), z_axis(home)) < 0.1, "a neutral stick returns home"
    # measured: at most 0.63 degrees over 70 random starts (0.24 in most), where
    # the turn passes the wrist singularity and joint 7 runs at its speed limit
    assert all(abs(_x2_tilt_deg(t)) < 1.0 for t in held[100:] + released[100:])


def _goal_axis(teleop):
    """The rotation goal's pointing axis (3,) the system drew after its last tick."""
    (goal,) = [overlay.vector for overlay in teleop.status.overlays if overlay.name == "rotation_goal"]
    return goal / np.linalg.norm(goal)


@given(x=st.floats(-1.0, 1.0), y=st.floats(-1.0, 1.0))
@example(x=1.0, y=1.0)
@example(x=-1.0, y=1.0)
@example(x=1.0, y=0.0)
@example(x=0.0, y=-1.0)
def test_no_deflection_turns_the_goal_further_than_alpha(png, x, y):
    """The paper: "a maximal angular displacement of +-alpha". The goal turns from home
    by alpha times the deflection's length, and a deflection longer than a full tilt
    (the stick's square: a full diagonal is (1, 1), 1.41 long) by alpha: never more."""
    start(png, seed=0)
    press(png, "mode")
    png.tick(JoystickSample())
    home = _goal_axis(png)  # a neutral stick's goal is home
    png.tick(JoystickSample(x=x, y=y))
    turned = angle_deg(_goal_axis(png), home)
    assert turned <= ALPHA_DEG + 1e-6
    assert turned == pytest.approx(ALPHA_DEG * min(1.0, float(np.hypot(x, y))), abs=1e-6)


@pytest.mark.parametrize(
    "stick", [{"x": 1.0, "y": 1.0}, {"x": -1.0, "y": -1.0}, {"x": 1.0}, {"y": 1.0}], ids=str
)
def test_a_full_deflection_turns_the_tool_by_alpha_on_the_diagonal_too(png, stick):
    """Held at full deflection, the tool comes to rest alpha from home, a full
    diagonal as a full tilt along one axis (before the tilt was taken within the
    unit disc, a diagonal turned it 63.6 degrees)."""
    home = start(png, seed=0)
    press(png, "mode")
    held = hold(png, JoystickSample(**stick), 4.0)
    assert not stopped_at_a_limit(held)
    assert angle_deg(z_axis(held[-1]), z_axis(home)) == pytest.approx(ALPHA_DEG, abs=0.5)


@pytest.mark.parametrize("system", ["png", "png-vel"])
@pytest.mark.parametrize("stick", [{"x": 0.7, "y": 0.7}, {"x": -0.7, "y": 0.7}], ids=["right", "left"])
def test_x2_stays_level_while_the_tool_turns_about_both_axes(system, stick):
    """The joint-7 feed-forward cancels what the turn does to x2: measured at most
    0.04 degrees of tilt here (without the feed-forward: 0.76)."""
    teleop = make_teleop(system)
    start(teleop, seed=0)
    press(teleop, "mode")
    ticks = hold(teleop, JoystickSample(**stick), 1.0) + hold(teleop, JoystickSample(), 1.0)
    assert max(abs(_x2_tilt_deg(t)) for t in ticks) < X2_TILT_DEG


@pytest.mark.parametrize("system", ["png", "png-vel"])
def test_forward_tilt_pitches_down_and_right_tilt_turns_right(system):
    """Both rotation modes, position and velocity control, turn the same way."""
    teleop = make_teleop(system)
    home = start(teleop, seed=0)
    press(teleop, "mode")
    down = hold(teleop, JoystickSample(y=1.0), 1.5)[-1]
    assert z_axis(down)[2] < z_axis(home)[2] - 0.5
    home = start(teleop, seed=0)
    press(teleop, "mode")
    right = hold(teleop, JoystickSample(x=1.0), 1.5)[-1]
    turn = np.cross(z_axis(home), z_axis(right))[2]
    assert turn < -0.5, "clockwise seen from above"


def test_travel_along_z3_at_full_speed_when_the_gripper_points_down_steeply():
    """z3 is z1 projected on the horizontal plane, normalised: pitched 50 degrees
    down, full stick still travels horizontally at the cap (left unnormalised,
    it travelled at cos 50 = 64 % of it). Measured after the ramp: within 0.3 %
    of the cap; 2 % allowed."""
    teleop = make_teleop("png", scene="banana")
    start(teleop, seed=0, offset_fraction=np.zeros(7))
    pitch = pin.exp3(np.radians(50.0) * np.array([0.0, 1.0, 0.0]))  # about +y: z1 from +x toward -z
    arm = ScriptedArm(teleop.scene)
    arm.move_to(teleop.snapshot(teleop.scene.observe()).pinch_pos, pitch @ POINT_FORWARD)
    teleop.system.reset(teleop.scene.arm_q)
    first = teleop.snapshot(teleop.scene.observe())
    pointing = z_axis(first)
    assert np.degrees(np.arcsin(-pointing[2])) == pytest.approx(50.0, abs=1.0), "the start is pitched"
    ticks = [first, *hold(teleop, JoystickSample(y=1.0), 0.6)]
    z3 = pointing * np.array([1.0, 1.0, 0.0]) / np.linalg.norm(pointing[:2])
    steps = np.diff([tick.pinch_pos for tick in ticks], axis=0)[15:] / teleop.control_dt_s  # after the ramp
    np.testing.assert_allclose(steps @ z3, LINEAR_M_S, rtol=0.02)
    assert np.abs(steps[:, 2]).max() < 0.002, "horizontally"


def test_leaving_rotation_keeps_the_orientation_and_reentering_rehomes(png):
    start(png, seed=5)
    home = press(png, "mode")
    hold(png, JoystickSample(y=0.6), 2.5)
    tilted = press(png, "mode")  # back to translation, stick at rest
    assert tilted.mode == "translation"
    kept = hold(png, JoystickSample(), 1.5)[-1]
    assert angle_deg(z_axis(kept), z_axis(tilted)) < 1.0
    assert angle_deg(z_axis(kept), z_axis(home)) == pytest.approx(0.6 * ALPHA_DEG, abs=2.5)
    rehomed = press(png, "mode")
    after = hold(png, JoystickSample(), 1.5)[-1]
    assert angle_deg(z_axis(after), z_axis(rehomed)) < 1.0, "the new home is where it was"


def test_twist_in_rotation_mode_rolls_the_gripper_and_keeps_x2_level(png):
    start(png, seed=2)
    before = press(png, "mode")
    theta = png.system.theta_align_rad
    ticks = hold(png, JoystickSample(twist=0.5), 1.0)
    assert png.system.theta_align_rad - theta == pytest.approx(0.5 * ANGULAR_RAD_S * 1.0, rel=0.02)
    after = hold(png, JoystickSample(), 1.0)[-1]
    # the gripper rolled about z1 (its x2 direction is level but the fingers turned)
    w0, w1 = before.pinch_quat, after.pinch_quat
    roll = 2 * np.degrees(np.arccos(min(1.0, abs(float(w0 @ w1)))))
    assert roll == pytest.approx(np.degrees(0.3), abs=3.0)
    assert angle_deg(z_axis(after), z_axis(before)) < 1.0
    # measured: 0.17 degrees (without the feed-forward of theta_align's rate: 2)
    assert all(abs(_x2_tilt_deg(t)) < X2_TILT_DEG for t in ticks[50:])


@given(seed=seeds, tilt=tilts, axis=st.sampled_from(["x", "y"]))
@example(seed=0, tilt=1.0, axis="x")
@example(seed=0, tilt=-0.6, axis="y")
def test_velocity_rotation_keeps_turning_and_stays_when_released(png_vel, seed, tilt, axis):
    start(png_vel, seed)
    home = press(png_vel, "mode")
    y, x = (tilt, 0.0) if axis == "y" else (0.0, tilt)
    held = hold_in_free_space(png_vel, JoystickSample(x=x, y=y), 1.0)
    halfway = angle_deg(z_axis(held[49]), z_axis(home))
    turned = angle_deg(z_axis(held[-1]), z_axis(home))
    # the way it turns, as in position control: forward tilt pitches the gripper
    # down, right tilt turns it clockwise seen from above
    if axis == "y":
        assert (z_axis(held[-1])[2] - z_axis(home)[2]) * np.sign(tilt) < 0.0
    else:
        assert np.cross(z_axis(home), z_axis(held[-1]))[2] * np.sign(tilt) < 0.0
    # Measured over 40 random starts and these examples: 0.946-1.00 of the turn at
    # the commanded rate after the 6 rad/s^2 ramp (at full tilt the levelling roll
    # takes a share of the cap), 0.50 of it in the second half second; after a
    # release at most 0.55 degrees more (the 18 rad/s^2 stop), then 0.014.
    rate = ANGULAR_RAD_S * abs(tilt)
    commanded = np.degrees(rate * (1.0 - rate / (2 * 6.0)))
    assert turned - halfway > 0.45 * commanded, "keeps turning while held"
    # within the cap (the levelling roll counts against it)
    assert 0.92 * commanded < turned < commanded * 1.01
    released = hold_in_free_space(png_vel, JoystickSample(), 1.5)
    assert angle_deg(z_axis(released[50]), z_axis(held[-1])) < 1.0
    assert angle_deg(z_axis(released[-1]), z_axis(released[50])) < 0.1, "stays where it is"


def test_pointing_straight_down_keeps_the_last_valid_z3():
    teleop = make_teleop("png", scene="banana")
    start(teleop, seed=0, offset_fraction=np.zeros(7))
    arm = ScriptedArm(teleop.scene)
    arm.move_to(np.array([0.50, 0.02, 0.30]), POINT_DOWN)
    teleop.system.reset(teleop.scene.arm_q)
    down = teleop.snapshot(teleop.scene.observe())
    assert down.z3 is None, "z3 is undefined when the gripper points straight down"
    ticks = hold(teleop, JoystickSample(y=1.0), 1.0)
    steps = [np.linalg.norm(b.pinch_pos - a.pinch_pos) for a, b in itertools.pairwise(ticks)]
    assert max(steps) < 1.5 * LINEAR_M_S * teleop.control_dt_s, "no jump"
    moved = ticks[-1].pinch_pos - down.pinch_pos
    assert np.linalg.norm(moved[:2]) > 0.06, "still travels, along the last valid z3"
    assert abs(moved[2]) < 0.003
    assert angle_deg(z_axis(ticks[-1]), z_axis(down)) < 1.0
    # and a sweep still turns the direction of travel
    before = teleop.system.status().overlays[0].vector
    hold(teleop, JoystickSample(x=1.0), 0.5)
    after = teleop.system.status().overlays[0].vector
    assert angle_deg(before, after) > 5.0


@pytest.mark.parametrize("system", ["png", "cartesian"])
@pytest.mark.parametrize("mode", ["translation", "rotation"])
def test_with_no_input_arriving_the_tool_holds_where_it_is(system, mode):
    """Nobody at the stick (input stopped arriving) is not a stick at rest: the tool
    stops where it is, even in Point and Go's position-controlled rotation, where a
    neutral stick would turn it back to where the mode began (0.6 x 45 = 27 degrees
    away here). Still within 0.1 s of the cut and, 1 s on, moved no further than the
    stop (2.5 mm: the stop of a release) or turned 1 degree."""
    teleop = make_teleop(system)
    start(teleop, seed=3)
    if mode == "rotation":
        press(teleop, "mode")
    moving = hold(teleop, JoystickSample(y=0.6), 1.0)[-1]
    absent = hold(teleop, JoystickSample(present=False), 1.0)
    assert np.linalg.norm(absent[-1].pinch_pos - moving.pinch_pos) < 0.0025
    assert angle_deg(z_axis(absent[-1]), z_axis(moving)) < 1.0
    assert np.linalg.norm(absent[-1].pinch_pos - absent[10].pinch_pos) < 0.0002, "still after 0.1 s"


def test_nobody_at_the_stick_after_a_twist_leaves_x2_level(png):
    """A twist in rotation mode, then the input stalls: theta_align holds, and joint 7
    keeps x2 level. (Before, the levelling fed forward the last twist's rate of
    theta_align, which no longer changed: x2 tilted 2.1 degrees and the gripper
    rolled while nobody drove it. Measured now: 0.24 degrees, the settling of the
    twist's end.)"""
    start(png, seed=3)
    press(png, "mode")
    hold(png, JoystickSample(twist=0.5), 0.5)
    theta = png.system.theta_align_rad
    absent = hold(png, JoystickSample(present=False), 1.0)
    assert png.system.theta_align_rad == theta
    assert max(abs(_x2_tilt_deg(tick)) for tick in absent) < X2_TILT_DEG


def test_a_stick_held_into_rotation_mode_holds_the_tool_until_neutral(png):
    """Issue 18: a stick held through the switch belongs to the mode before. The
    position-controlled rotation ignores it until neutral: the goal stays home, so
    the tool holds (measured: 0.4 mm, 0.002 degrees) and the twist rolls nothing;
    after neutral a tilt tips it as far as it goes (0.6 x 45 = 27 degrees)."""
    start(png, seed=3)
    stick = JoystickSample(y=0.6, twist=0.5)
    hold(png, stick, 0.3)  # travelling forward and up
    switched = png.tick(JoystickSample(y=0.6, twist=0.5, buttons=frozenset({"mode"})))
    theta = png.system.theta_align_rad
    held = hold(png, stick, 0.5)
    assert switched.mode == "rotation"
    assert png.system.status().waits_for_neutral
    assert max(np.linalg.norm(tick.pinch_pos - switched.pinch_pos) for tick in held) < 0.0025
    assert max(angle_deg(z_axis(tick), z_axis(switched)) for tick in held) < 1.0, "not tipped"
    assert png.system.theta_align_rad == theta, "not rolled"
    hold(png, JoystickSample(), 0.05)
    assert not png.system.status().waits_for_neutral
    tipped = hold(png, JoystickSample(y=0.6), 0.8)[-1]
    assert angle_deg(z_axis(tipped), z_axis(switched)) > 20.0
