"""The robot model against the Kinova Gen3 reference (shared/reference/kinova-gen3.md)."""

import mujoco
import numpy as np
import pytest

from scenes import make_scene
from scenes.robot import ARM_JOINTS, FLANGE_SITE, PINCH_SITE, WRIST_CENTER_SITE

# Poses and flange positions (m) from the reference table.
REFERENCE_POSES = {
    "zero": ((0, 0, 0, 0, 0, 0, 0), (0, -0.02485, 1.18738), (0, 0, 1)),
    "home": ((0, 15, 180, -130, 0, 55, 90), (0.45667, 0.00135, 0.43372), (1, 0, 0)),
    "retract": ((0, -20, 180, -146, 0, -50, 90), (0.1221, 0.0014, 0.3284), None),
}
REFERENCE_TABLE_TOL_M = 6e-5
"""The table rounds to 5 (retract: 4) decimals."""


@pytest.fixture(scope="module")
def scene():
    return make_scene("banana")


def _set_pose(scene, q_deg):
    scene.data.qpos[scene.robot.arm_qpos] = np.deg2rad(q_deg)
    mujoco.mj_forward(scene.model, scene.data)


@pytest.mark.parametrize("pose", REFERENCE_POSES)
def test_flange_matches_reference_table(scene, pose):
    q_deg, flange_pos, flange_z = REFERENCE_POSES[pose]
    _set_pose(scene, q_deg)
    np.testing.assert_allclose(
        scene.site_pos(scene.robot.flange_site), flange_pos, atol=REFERENCE_TABLE_TOL_M
    )
    if flange_z is not None:
        np.testing.assert_allclose(scene.site_rot(scene.robot.flange_site)[:, 2], flange_z, atol=1e-6)


def test_wrist_center_and_pinch_at_home(scene):
    _set_pose(scene, REFERENCE_POSES["home"][0])
    np.testing.assert_allclose(
        scene.site_pos(scene.robot.wrist_center_site), (0.28921, 0.00118, 0.43372), atol=1e-5
    )
    flange = scene.site_pos(scene.robot.flange_site)
    # Fingertip centre about 0.12 m beyond the flange, along the flange z axis.
    pinch_offset = scene.site_pos(scene.robot.pinch_site) - flange
    np.testing.assert_allclose(pinch_offset, 0.12 * scene.site_rot(scene.robot.flange_site)[:, 2], atol=1e-9)


def test_names_ranges_and_masses(scene):
    model = scene.model
    assert [model.joint(i).name for i in range(7)] == list(ARM_JOINTS)
    for site in (FLANGE_SITE, PINCH_SITE, WRIST_CENTER_SITE):
        assert model.site(site).id >= 0
    limited = {"joint_2": 2.24, "joint_4": 2.57, "joint_6": 2.09}
    for name in ARM_JOINTS:
        joint = model.joint(name)
        if name in limited:
            np.testing.assert_allclose(joint.range, (-limited[name], limited[name]))
        else:
            assert not model.jnt_limited[joint.id], f"{name} is continuous on the Gen3"
    masses = [1.697, 1.3773, 1.1636, 1.1636, 0.9302, 0.6781, 0.6781, 0.5]
    links = ["base_link", "shoulder_link", "half_arm_1_link", "half_arm_2_link", "forearm_link"]
    links += ["spherical_wrist_1_link", "spherical_wrist_2_link", "bracelet_link"]
    np.testing.assert_allclose([model.body(b).mass[0] for b in links], masses)
    gripper = sum(model.body(b).mass[0] for b in ("gripper_base", "finger_left", "finger_right"))
    assert gripper == pytest.approx(0.78, abs=0.01)


def test_actuators_follow_the_reference(scene):
    model = scene.model
    assert model.opt.timestep == 0.002
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for name in ARM_JOINTS:
        actuator = model.actuator(name)
        large = int(name[-1]) <= 4
        kp, kv, force = (2000, 100, 105) if large else (500, 50, 52)
        assert actuator.gainprm[0] == kp
        assert actuator.biasprm[1:3].tolist() == [-kp, -kv]
        np.testing.assert_allclose(actuator.forcerange, (-force, force))


def test_gravity_compensated_servo_does_not_sag(scene):
    scene.reset(seed=0, noise=False)
    flange_start = scene.site_pos(scene.robot.flange_site)
    scene.step(1000)
    # The reference measured 4.6 mm of sag without compensation, 0 with it.
    assert np.linalg.norm(scene.site_pos(scene.robot.flange_site) - flange_start) < 1e-4


def test_gripper_opens_85_mm_and_closes_to_its_stop(scene):
    scene.reset(seed=0, noise=False)
    model, data = scene.model, scene.data
    left, right = model.geom("pad_left").id, model.geom("pad_right").id

    def gap():
        # distance between the pads' inner faces, along the gripper's y axis
        y_axis = scene.site_rot(scene.robot.pinch_site)[:, 1]
        centres = (data.geom_xpos[left] - data.geom_xpos[right]) @ y_axis
        return centres - model.geom_size[left][1] - model.geom_size[right][1]

    assert gap() == pytest.approx(0.085, abs=1e-4)
    scene.set_gripper(1.0)
    scene.step(500)
    assert scene.gripper_closed_fraction == pytest.approx(1.0, abs=0.02)
    assert gap() == pytest.approx(0.0, abs=0.002)
