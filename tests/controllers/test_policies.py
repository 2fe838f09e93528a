"""The scripted task policies and their demonstrations, with physics in the loop.

One demonstration per task (module scope) is shared by the tests that read it.
"""

import numpy as np
import pytest

from controllers.diff_ik import DifferentialIK
from controllers.errors import ControllerError, InvalidInputError
from controllers.kinematics import Kinematics
from controllers.policies import TASK_POLICIES, UnknownTaskError, demonstrate, randomise_placement
from controllers.policies import demonstrator as demonstrator_module
from controllers.policies.placement import BANANA_SHIFT_X_M, BANANA_SHIFT_Y_M, DOOR_CRACKED_DEG
from controllers.settings import ControlSettings
from scenes import make_scene
from scenes.robot import HOME_Q_RAD, JOINT_SPEED_LIMIT_RAD_S

SEED = 3
TASKS = ("banana", "cereal", "cabinet")
CONTROL_DT_S = 0.01
"""The paper's control rate, 100 Hz."""
SETTINGS = ControlSettings()


@pytest.fixture(scope="module")
def demonstrations():
    return {task: demonstrate(task, SEED) for task in TASKS}


def test_the_three_user_study_tasks_have_policies():
    assert set(TASK_POLICIES) == set(TASKS)


@pytest.mark.parametrize("task", TASKS)
def test_a_demonstration_succeeds_by_the_tasks_own_test_and_stops_there(demonstrations, task):
    demonstration = demonstrations[task]
    assert demonstration.success
    assert demonstration.duration_s < demonstrator_module.TIME_LIMIT_S[task]
    assert demonstration.duration_s == pytest.approx(demonstration.t[-1] + CONTROL_DT_S)


def test_the_banana_counts_only_once_let_go_of(demonstrations):
    """The task's success needs the banana resting in the bowl untouched: by then the
    gripper closed on it, then opened again."""
    gripper = demonstrations["banana"].gripper
    closed = np.flatnonzero(gripper == 1.0)
    assert closed.size > 0, "it was grasped"
    after = gripper[closed[-1] + 1 :]
    assert after.size > 0
    assert (after == 0.0).all(), "and let go of"


@pytest.mark.parametrize("task", TASKS)
def test_ticks_are_at_the_control_rate(demonstrations, task):
    t = demonstrations[task].t
    assert t[0] == 0.0
    assert np.allclose(np.diff(t), CONTROL_DT_S)


@pytest.mark.parametrize("task", TASKS)
def test_joint_velocities_keep_the_datasheet_speeds(demonstrations, task):
    assert (np.abs(demonstrations[task].qd) <= JOINT_SPEED_LIMIT_RAD_S + 1e-9).all()


@pytest.mark.parametrize("task", TASKS)
def test_joints_stay_inside_their_ranges(demonstrations, task):
    kinematics = Kinematics()
    q = demonstrations[task].q
    limited = np.isfinite(kinematics.lower_rad)
    assert (q[:, limited] >= kinematics.lower_rad[limited]).all()
    assert (q[:, limited] <= kinematics.upper_rad[limited]).all()


@pytest.mark.parametrize("task", TASKS)
def test_the_task_space_command_keeps_the_control_systems_caps(demonstrations, task):
    demonstration = demonstrations[task]
    assert np.linalg.norm(demonstration.pinch_velocity, axis=1).max() <= SETTINGS.linear_speed_m_s
    assert np.linalg.norm(demonstration.angular_velocity, axis=1).max() <= SETTINGS.angular_speed_rad_s
    assert set(np.unique(demonstration.gripper)) <= {0.0, 1.0}


@pytest.mark.parametrize("task", TASKS)
def test_the_joint_command_is_the_differential_ik_of_the_task_space_command(demonstrations, task):
    """The seam: each tick's qd is DifferentialIK on the pinch Jacobian at the measured q."""
    demonstration = demonstrations[task]
    kinematics = Kinematics()
    ik = DifferentialIK(kinematics.lower_rad, kinematics.upper_rad, SETTINGS)
    ik.set_posture(HOME_Q_RAD)
    for k in np.linspace(0, len(demonstration.t) - 1, 25).astype(int):
        kinematics.update(demonstration.q[k])
        twist = np.concatenate([demonstration.pinch_velocity[k], demonstration.angular_velocity[k]])
        qd, _ = ik.solve(demonstration.q[k], kinematics.jacobian("pinch"), twist, CONTROL_DT_S)
        np.testing.assert_allclose(demonstration.qd[k], qd, atol=1e-12)


@pytest.mark.parametrize("task", TASKS)
def test_phases_follow_the_policys_plan_in_order(demonstrations, task):
    demonstration = demonstrations[task]
    scene = make_scene(task)
    policy = TASK_POLICIES[task]()
    policy.reset(scene)
    visited = list(dict.fromkeys(demonstration.phase))
    plan = [*policy.phases, "done"]
    assert visited == plan[: len(visited)]
    assert len(visited) >= 3, "it got past approaching"


def test_the_same_seed_gives_the_same_demonstration(demonstrations):
    again = demonstrate("cabinet", SEED)
    first = demonstrations["cabinet"]
    for field in ("t", "q", "qd", "gripper", "pinch_velocity", "angular_velocity"):
        np.testing.assert_array_equal(getattr(again, field), getattr(first, field))
    assert again.phase == first.phase
    assert again.success == first.success


def test_an_unknown_task_is_refused_naming_the_valid_ones():
    valid = "valid tasks: banana, cereal, cabinet"
    with pytest.raises(UnknownTaskError, match=f"unknown task 'rotation'; {valid}"):
        demonstrate("rotation", 0)
    assert issubclass(UnknownTaskError, ControllerError)


def test_a_policy_refuses_another_tasks_scene():
    with pytest.raises(InvalidInputError, match="the banana policy runs the banana scene, not 'cabinet'"):
        TASK_POLICIES["banana"]().reset(make_scene("cabinet"))


def test_a_demonstration_stops_at_its_time_limit(monkeypatch):
    monkeypatch.setitem(demonstrator_module.TIME_LIMIT_S, "cabinet", 0.5)
    demonstration = demonstrate("cabinet", SEED)
    assert not demonstration.success
    assert len(demonstration.t) == round(0.5 / CONTROL_DT_S)


def test_the_placement_moves_the_props_within_its_ranges_and_follows_the_seed():
    scene = make_scene("banana")
    banana = scene.model.body("banana").id
    scene.reset(0)
    rest = scene.data.xpos[banana].copy()
    moved = []
    for seed in (0, 1):
        scene.reset(seed)
        randomise_placement(scene, seed)
        moved.append(scene.data.xpos[banana] - rest)
    for shift in moved:
        assert abs(shift[0]) <= BANANA_SHIFT_X_M + 0.002
        assert abs(shift[1]) <= BANANA_SHIFT_Y_M + 0.002
        assert abs(shift[2]) < 0.002, "it lies on the plate still"
    assert np.linalg.norm(moved[0] - moved[1]) > 1e-3, "another seed, another placement"


def test_the_door_starts_closed_or_barely_open_within_the_placement_range():
    """From the scene's closed door (the paper's) to a few degrees open, where the gap
    at the door's free edge is still narrower than the open fingers (85 mm)."""
    scene = make_scene("cabinet")
    angles = []
    for seed in range(5):
        scene.reset(seed)
        randomise_placement(scene, seed)
        angles.append(scene.observe().progress["door_angle_deg"])
    assert all(-0.1 <= angle <= DOOR_CRACKED_DEG + 0.5 for angle in angles)
    door_width_m = 0.36
    assert door_width_m * np.sin(np.radians(max(angles))) < 0.085
    assert len(set(np.round(angles, 3))) == len(angles)
