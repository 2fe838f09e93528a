"""Pinocchio kinematics against MuJoCo (same MJCF) and against finite differences."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from controllers import FRAMES, Kinematics, UnknownFrameError
from scenes import make_scene
from scenes.robot import HOME_Q_RAD

JOINT_BOUNDS_RAD = [(-np.pi, np.pi), (-2.24, 2.24), (-np.pi, np.pi), (-2.57, 2.57)]
JOINT_BOUNDS_RAD += [(-np.pi, np.pi), (-2.09, 2.09), (-np.pi, np.pi)]
joint_configs = st.tuples(*[st.floats(lo, hi) for lo, hi in JOINT_BOUNDS_RAD]).map(np.array)


@pytest.fixture(scope="module")
def kinematics():
    return Kinematics()


@pytest.fixture(scope="module")
def scene():
    return make_scene("cabinet")


@given(q=joint_configs)
@example(q=HOME_Q_RAD)
def test_matches_mujoco_to_a_nanometre(kinematics, scene, q):
    scene.data.qpos[scene.robot.arm_qpos] = q
    mujoco.mj_forward(scene.model, scene.data)
    kinematics.update(q)
    for frame in FRAMES:
        site = scene.model.site(frame).id
        np.testing.assert_allclose(kinematics.position(frame), scene.site_pos(site), atol=1e-9)
        np.testing.assert_allclose(kinematics.rotation(frame), scene.site_rot(site), atol=1e-9)


@given(q=joint_configs)
@example(q=HOME_Q_RAD)
def test_jacobian_matches_mujoco(kinematics, scene, q):
    scene.data.qpos[scene.robot.arm_qpos] = q
    mujoco.mj_forward(scene.model, scene.data)
    kinematics.update(q)
    for frame in FRAMES:
        jac_pos, jac_rot = np.zeros((3, scene.model.nv)), np.zeros((3, scene.model.nv))
        mujoco.mj_jacSite(scene.model, scene.data, jac_pos, jac_rot, scene.model.site(frame).id)
        expected = np.vstack([jac_pos, jac_rot])[:, scene.robot.arm_dof]
        np.testing.assert_allclose(kinematics.jacobian(frame), expected, atol=1e-9)


@given(q=joint_configs)
@example(q=HOME_Q_RAD)
def test_jacobian_matches_finite_differences(kinematics, q):
    h = 1e-6
    for frame in FRAMES:
        kinematics.update(q)
        jacobian = kinematics.jacobian(frame)
        numeric = np.zeros((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            kinematics.update(q + dq)
            pos_plus, rot_plus = kinematics.position(frame), kinematics.rotation(frame)
            kinematics.update(q - dq)
            pos_minus, rot_minus = kinematics.position(frame), kinematics.rotation(frame)
            numeric[:3, i] = (pos_plus - pos_minus) / (2 * h)
            # angular velocity in the base frame: log of the rotation between the two
            numeric[3:, i] = pin.log3(rot_plus @ rot_minus.T) / (2 * h)
        np.testing.assert_allclose(jacobian, numeric, atol=1e-7)


def test_wrist_center_does_not_move_with_the_wrist_joints_5_to_7(kinematics):
    # The sweep of Point and Go turns about the wrist centre: joints 6 and 7
    # leave it in place, and joint 5's axis passes 0.175 mm from it (the
    # chain's 0.00017505 m offset), so at 1 rad/s it moves 0.175 mm/s.
    kinematics.update(np.deg2rad([0, 15, 180, -130, 0, 55, 90]))
    linear = kinematics.jacobian("wrist_center")[:3]
    np.testing.assert_allclose(linear[:, 5:], 0.0, atol=1e-12)
    assert np.linalg.norm(linear[:, 4]) == pytest.approx(0.00017505, rel=1e-3)


def test_unknown_frame_lists_the_valid_ones(kinematics):
    with pytest.raises(UnknownFrameError, match="valid frames: flange, pinch, wrist_center"):
        kinematics.position("gripper_tip")
