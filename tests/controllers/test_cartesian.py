"""Cartesian mode switching, with physics in the loop: base-frame translation, tool-frame rotation."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from controllers import JoystickSample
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

seeds = st.integers(0, 2**31 - 1)
offsets = st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7).map(np.array)
LINEAR_M_S = 0.10


@pytest.fixture(scope="module")
def cartesian():
    return make_teleop("cartesian")


def _rotation_vector(first_quat, last_quat):
    """The rotation (3,) [rad], base frame, from one wxyz orientation to another."""

    def matrix(quat):
        return pin.Quaternion(quat[0], quat[1], quat[2], quat[3]).toRotationMatrix()

    return pin.log3(matrix(last_quat) @ matrix(first_quat).T)


@given(
    seed=seeds, offset=offsets, axis=st.sampled_from(["x", "y", "twist"]), sign=st.sampled_from([-1.0, 1.0])
)
@example(seed=0, offset=np.zeros(7), axis="x", sign=1.0)
@example(seed=0, offset=np.zeros(7), axis="twist", sign=-1.0)
def test_translation_moves_along_the_base_axes(cartesian, seed, offset, axis, sign):
    first = start(cartesian, seed, offset)
    stick = {"x": 0.0, "y": 0.0, "twist": 0.0, axis: sign}
    ticks = hold_in_free_space(cartesian, JoystickSample(**stick), 1.0)
    moved = ticks[-1].pinch_pos - first.pinch_pos
    # y: +x of the base; x: toward the user's right (-y); twist: up (+z)
    expected = {"y": np.array([1.0, 0, 0]), "x": np.array([0, -1.0, 0]), "twist": np.array([0, 0, 1.0])}[axis]
    along = moved @ expected * sign
    # Measured over 40 random starts free of the limits: within 0.55 % of the
    # ramp's distance (slower only at a joint's range or speed limit), and 0.07 mm
    # off the axis.
    if stopped_at_a_limit(ticks) or at_a_speed_limit(ticks, cartesian.control_dt_s):
        assert 0.01 < along < expected_travel_m(LINEAR_M_S, 1.0) * 1.02
    else:
        assert along == pytest.approx(expected_travel_m(LINEAR_M_S, 1.0), rel=0.02)
    assert np.linalg.norm(moved - along * sign * expected) < 0.0005
    assert angle_deg(z_axis(ticks[-1]), z_axis(first)) < 1.0


@given(seed=seeds, offset=offsets, axis=st.sampled_from([0, 1, 2]))
@example(seed=0, offset=np.zeros(7), axis=0)
# joint 6 turns through 0 (the wrist singularity), joints 5 and 7 at their speed limits
@example(seed=1189, offset=np.array([0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0]), axis=1)
def test_rotation_turns_about_the_tools_own_axes(cartesian, seed, offset, axis):
    start(cartesian, seed, offset)
    entered = press(cartesian, "mode")
    assert entered.mode == "rotation"
    stick = [{"y": 0.5}, {"x": 0.5}, {"twist": 0.5}][axis]  # y -> x1, x -> y1, twist -> z1
    tool_axis = cartesian.system.status().tool_rot[:, axis]
    ticks = hold_in_free_space(cartesian, JoystickSample(**stick), 1.0)
    # Angular velocity, once under way, about the tool's own axis (which stays put
    # while the tool turns about it), at half the full speed.
    omega = _rotation_vector(ticks[40].pinch_quat, ticks[90].pinch_quat) / 0.5
    # Measured over 40 random starts: within 0.4 % of the speed, 0.25 degrees of
    # the axis, the fingertips within 0.15 mm.
    if stopped_at_a_limit(ticks) or at_a_speed_limit(ticks[40:91], cartesian.control_dt_s):
        # Slowed by a limit, and where the wrist passes its singularity the damped IK
        # gives up orientation before position (docs/control.md): measured 2.5 degrees
        # off the axis in the worst start found (seed 1189 above).
        assert np.linalg.norm(omega) <= 0.5 * 0.6 * 1.02
        assert angle_deg(omega, tool_axis) < 4.0
    else:
        assert np.linalg.norm(omega) == pytest.approx(0.5 * 0.6, rel=0.02)
        assert angle_deg(omega, tool_axis) < 1.0
    assert np.linalg.norm(ticks[-1].pinch_pos - entered.pinch_pos) < 0.001, "turns about the fingertips"


def test_same_input_turns_the_tool_differently_in_different_poses(cartesian):
    """The paper's Fig. 2: rotate the gripper 90 degrees about z1 and y turns it elsewhere."""
    start(cartesian, seed=3, offset_fraction=np.zeros(7))
    first_home = press(cartesian, "mode")
    first = _rotation_vector(
        first_home.pinch_quat, hold(cartesian, JoystickSample(y=0.5), 0.5)[-1].pinch_quat
    )
    hold(cartesian, JoystickSample(twist=1.0), np.pi / 2 / 0.6)  # 90 degrees about z1
    second_home = hold(cartesian, JoystickSample(), 0.5)[-1]
    second = _rotation_vector(
        second_home.pinch_quat, hold(cartesian, JoystickSample(y=0.5), 0.5)[-1].pinch_quat
    )
    assert angle_deg(first, second) > 60.0
