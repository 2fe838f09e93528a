"""scenes/poses.py against MuJoCo's own quaternion functions, on random turns and
vectors, and its two directions against each other."""

import mujoco
import numpy as np

from scenes import make_scene, poses

RNG = np.random.default_rng(7)


def _turns(n: int) -> np.ndarray:
    q = RNG.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_products_and_turns_are_mujocos():
    a, b, v = _turns(50), _turns(50), RNG.normal(size=(50, 3))
    products, turned = poses.quat_multiply(a, b), poses.rotate(a, v)
    for i in range(50):
        product, vector = np.empty(4), np.empty(3)
        mujoco.mju_mulQuat(product, a[i], b[i])
        mujoco.mju_rotVecQuat(vector, v[i], a[i])
        np.testing.assert_allclose(products[i], product, atol=1e-12)
        np.testing.assert_allclose(turned[i], vector, atol=1e-12)


def test_a_pose_in_its_parents_frame_is_mujocos_and_composes_back():
    parent_positions, parent_wxyzs = RNG.normal(size=(50, 3)), _turns(50)
    positions, wxyzs = RNG.normal(size=(50, 3)), _turns(50)
    local_positions, local_wxyzs = poses.relative(positions, wxyzs, parent_positions, parent_wxyzs)
    for i in range(50):  # MuJoCo: the parent's inverse, then the pose in it
        inverse_position, inverse_wxyz = np.empty(3), np.empty(4)
        mujoco.mju_negPose(inverse_position, inverse_wxyz, parent_positions[i], parent_wxyzs[i])
        position, wxyz = np.empty(3), np.empty(4)
        mujoco.mju_mulPose(position, wxyz, inverse_position, inverse_wxyz, positions[i], wxyzs[i])
        np.testing.assert_allclose(local_positions[i], position, atol=1e-12)
        np.testing.assert_allclose(local_wxyzs[i], wxyz, atol=1e-12)
    back_positions, back_wxyzs = poses.composed(parent_positions, parent_wxyzs, local_positions, local_wxyzs)
    np.testing.assert_allclose(back_positions, positions, atol=1e-12)
    np.testing.assert_allclose(back_wxyzs, wxyzs, atol=1e-12)


def test_an_arm_links_pose_in_its_parents_is_the_models_at_the_joints_angle():
    """A hinge at its link's origin: the link's position in its parent's frame is the
    model's body_pos whatever the angle, and its turn is body_quat then the joint's."""
    scene = make_scene("banana")
    model, data = scene.model, scene.data
    data.qpos[scene.robot.arm_qpos] += RNG.uniform(-1, 1, size=7)
    mujoco.mj_kinematics(model, data)
    for address in scene.robot.arm_qpos:
        (joint,) = np.flatnonzero(model.jnt_qposadr == address)
        body, parent = model.jnt_bodyid[joint], model.body_parentid[model.jnt_bodyid[joint]]
        position, wxyz = poses.relative(
            data.xpos[body][None], data.xquat[body][None], data.xpos[parent][None], data.xquat[parent][None]
        )
        np.testing.assert_allclose(position[0], model.body_pos[body], atol=1e-9)
        turn, expected = np.empty(4), np.empty(4)
        mujoco.mju_axisAngle2Quat(turn, model.jnt_axis[joint], data.qpos[address] - model.qpos0[address])
        mujoco.mju_mulQuat(expected, model.body_quat[body], turn)
        np.testing.assert_allclose(np.abs(wxyz[0] @ expected), 1.0, atol=1e-9)
