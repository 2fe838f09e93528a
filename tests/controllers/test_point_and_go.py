"""Point and Go, with physics in the loop, against the paper's Methods.

Every property is checked on the robot as simulated (MuJoCo, position servos,
contacts) from many start poses: the command must be tracked, not only computed.
"""

import itertools

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers import JoystickSample
from controllers.frames import frame2_axes, level_theta_align
from tests.driving import (
    angle_deg,
    hold,
    hold_in_free_space,
    make_teleop,
    press,
    start,
    stopped_at_a_limit,
    z_axis,
)
from tests.scripted import POINT_DOWN, ScriptedArm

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


@given(seed=seeds, offset=offsets, y=st.floats(0.4, 1.0))
def test_forward_travels_along_z3_without_drift(png, seed, offset, y):
    first = start(png, seed, offset)
    ticks = hold_in_free_space(png, JoystickSample(y=y), 1.5)
    moved = ticks[-1].pinch_pos - first.pinch_pos
    along = moved @ first.z3
    # travels where the gripper points, at the commanded speed after the servo lag
    # (or stops short at a joint limit)
    assert along > 0.7 * y * LINEAR_M_S * 1.5 or (along > 0.01 and stopped_at_a_limit(ticks))
    off_axis = moved - along * first.z3
    assert abs(off_axis[2]) < 0.002, "vertical drift"
    assert np.linalg.norm(off_axis) < 0.003
    assert angle_deg(z_axis(ticks[-1]), z_axis(first)) < 1.0, "the tool turned"
    assert all(abs(_x2_tilt_deg(t)) < 2.0 for t in ticks)


@given(seed=seeds, offset=offsets)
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
def test_twist_moves_purely_vertically(png, seed, offset, twist):
    first = start(png, seed, offset)
    ticks = hold_in_free_space(png, JoystickSample(twist=twist), 1.5)
    moved = ticks[-1].pinch_pos - first.pinch_pos
    rise = moved[2] * np.sign(twist)
    assert rise > 0.7 * abs(twist) * LINEAR_M_S * 1.5 or (rise > 0.01 and stopped_at_a_limit(ticks))
    assert np.linalg.norm(moved[:2]) < 0.003
    assert angle_deg(z_axis(ticks[-1]), z_axis(first)) < 1.0
    assert all(abs(_x2_tilt_deg(t)) < 2.0 for t in ticks)


@given(seed=seeds, offset=offsets, x=tilts)
def test_sweep_turns_z3_about_the_wrist_centre(png, seed, offset, x):
    first = start(png, seed, offset)
    ticks = hold_in_free_space(png, JoystickSample(x=x), 1.5)
    last = ticks[-1]
    assert np.linalg.norm(last.wrist_center - first.wrist_center) < 0.003
    # z3 turned about the vertical, clockwise seen from above for a right tilt
    turn = np.degrees(np.arctan2(np.cross(first.z3, last.z3)[2], first.z3 @ last.z3))
    assert -turn * np.sign(x) > 10.0
    # the fingertips swing (the sweep does not hold the end-effector in place) at constant height
    assert np.linalg.norm(last.pinch_pos - first.pinch_pos) > 0.04
    assert abs(last.pinch_pos[2] - first.pinch_pos[2]) < 0.003
    assert all(abs(_x2_tilt_deg(t)) < 2.0 for t in ticks)


def _expected_goal_axis(first_tick, y, x):
    """z1 after a rotation of home by alpha about x2 (y tilt) and y2 (x tilt), x2 level."""
    rot = np.column_stack([first_tick.x2, np.cross(z_axis(first_tick), first_tick.x2), z_axis(first_tick)])
    x2, y2 = frame2_axes(rot, level_theta_align(rot))
    turn = np.radians(ALPHA_DEG) * (y * x2 - x * y2)
    return pin.exp3(turn) @ z_axis(first_tick)


@given(seed=seeds, offset=offsets, tilt=tilts, axis=st.sampled_from(["x", "y"]))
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
    if stopped_at_a_limit(held):
        # stopped short by a joint limit, but on the arc from home toward the goal
        assert reached + to_goal == pytest.approx(ALPHA_DEG * abs(tilt), abs=2.0)
        assert reached > 5.0
    else:
        # settles at alpha x tilt from home, about the right axis
        assert reached == pytest.approx(ALPHA_DEG * abs(tilt), abs=2.0)
        assert to_goal < 2.0
    assert np.linalg.norm(held[-1].pinch_pos - home.pinch_pos) < 0.003, "rotates about the fingertips"
    released = hold_in_free_space(png, JoystickSample(), 4.0)
    assert angle_deg(z_axis(released[-1]), z_axis(home)) < 1.0, "a neutral stick returns home"
    assert all(abs(_x2_tilt_deg(t)) < 2.0 for t in held[100:] + released[100:])


def test_forward_tilt_pitches_down_and_right_tilt_turns_right(png):
    home = start(png, seed=0)
    press(png, "mode")
    down = hold(png, JoystickSample(y=1.0), 2.0)[-1]
    assert z_axis(down)[2] < z_axis(home)[2] - 0.5
    hold(png, JoystickSample(), 2.0)
    right = hold(png, JoystickSample(x=1.0), 2.0)[-1]
    turn = np.cross(z_axis(home), z_axis(right))[2]
    assert turn < -0.5, "clockwise seen from above"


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
    assert all(abs(_x2_tilt_deg(t)) < 2.0 for t in ticks[50:])


@given(seed=seeds, tilt=tilts, axis=st.sampled_from(["x", "y"]))
def test_velocity_rotation_keeps_turning_and_stays_when_released(png_vel, seed, tilt, axis):
    start(png_vel, seed)
    home = press(png_vel, "mode")
    y, x = (tilt, 0.0) if axis == "y" else (0.0, tilt)
    held = hold_in_free_space(png_vel, JoystickSample(x=x, y=y), 1.0)
    halfway = angle_deg(z_axis(held[49]), z_axis(home))
    turned = angle_deg(z_axis(held[-1]), z_axis(home))
    commanded = np.degrees(ANGULAR_RAD_S * abs(tilt) * 1.0)
    assert turned - halfway > 0.35 * commanded, "keeps turning while held"
    # within the cap (the levelling roll counts against it), after the servo's lag
    assert 0.75 * commanded < turned < commanded + 1.0
    # Released, it decelerates within the acceleration cap (0.1 s: ~1.7 degrees
    # from full speed) and stays.
    released = hold_in_free_space(png_vel, JoystickSample(), 1.5)
    assert angle_deg(z_axis(released[50]), z_axis(held[-1])) < 2.5
    assert angle_deg(z_axis(released[-1]), z_axis(released[50])) < 0.5, "stays where it is"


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
