"""Every scene compiles, resets from seeds with the paper's start noise and simulates stably."""

import mujoco
import numpy as np
import pytest

from scenes import SCENE_NAMES, TaskOptionError, UnknownSceneError, make_scene, make_task
from scenes.contacts import body_mask, touching
from scenes.kitchen import TABLE_TOP_Z
from scenes.robot import HOME_Q_RAD
from scenes.tasks.rotation import BOARD_FACE_X, TARGETS
from scenes.tasks.translation import POSITIONS

SEEDS = (0, 1, 7)
TWENTY_DEG = np.deg2rad(20)
# The paper's start noise, by joint (1-based), per experiment.
PAPER_NOISE = {
    "banana": {5: TWENTY_DEG, 6: TWENTY_DEG, 7: np.pi},
    "cereal": {5: TWENTY_DEG, 6: TWENTY_DEG, 7: np.pi},
    "cabinet": {5: TWENTY_DEG, 6: TWENTY_DEG, 7: np.pi},
    "rotation": {7: np.pi},
    "translation": {5: TWENTY_DEG, 7: np.pi},
    "practice": {5: TWENTY_DEG, 6: TWENTY_DEG, 7: np.pi},  # the tutorials start as the user study
}


@pytest.fixture(scope="module", params=SCENE_NAMES)
def scene(request):
    return make_scene(request.param)


def test_registry_has_the_five_scenes_and_the_practice():
    assert set(SCENE_NAMES) == {"banana", "cereal", "cabinet", "rotation", "translation", "practice"}


def test_unknown_scene_lists_the_valid_names():
    with pytest.raises(UnknownSceneError) as error:
        make_task("kitchen")
    assert str(error.value) == (
        "unknown scene 'kitchen'; valid scenes: banana, cereal, cabinet, rotation, translation, practice"
    )


@pytest.mark.parametrize(
    ("name", "options", "message"),
    [
        ("rotation", {"target": "orange"}, "valid targets: red, green, blue, yellow, purple"),
        ("translation", {"position": "middle"}, "valid: left, right"),
        ("cereal", {"success_fraction": 0.0}, "success_fraction must be in"),
        ("cabinet", {"open_angle_deg": 200}, "open_angle_deg must be in"),
        ("cabinet", {"start_angle_deg": -5.0}, r"start_angle_deg must be in \[0, 120\)"),
        ("cabinet", {"start_angle_deg": 95.0}, r"open_angle_deg must be in \(start_angle_deg, 120\]"),
    ],
)
def test_bad_task_options_are_refused(name, options, message):
    with pytest.raises(TaskOptionError, match=message):
        make_task(name, **options)


def test_user_view_camera_exists(scene):
    assert scene.model.camera("user_view").id >= 0


NOISE_SEEDS = range(100)
REACH = 0.9
"""Of 100 uniform draws, the largest on each side reaches 0.9 of the half-width but
with probability 0.9**100 (3e-5): a narrower noise (15 degrees instead of 20 is 0.75)
fails."""


def test_start_noise_is_the_papers(scene):
    widths = PAPER_NOISE[scene.name]
    starts = np.array([scene.reset(seed) for seed in NOISE_SEEDS]) - HOME_Q_RAD  # (100, 7)
    for joint in range(1, 8):
        offsets = starts[:, joint - 1]
        width = widths.get(joint, 0.0)
        assert np.all(np.abs(offsets) <= width + 1e-12), f"joint {joint}"
        if width:
            assert offsets.max() >= REACH * width, f"joint {joint}: noise short of +{width:.3f} rad"
            assert offsets.min() <= -REACH * width, f"joint {joint}: noise short of -{width:.3f} rad"


def test_reset_without_noise_is_the_home_pose(scene):
    np.testing.assert_allclose(scene.reset(seed=3, noise=False), HOME_Q_RAD)


def test_same_seed_same_state(scene):
    scene.reset(seed=5)
    first = scene.data.qpos.copy(), scene.data.qvel.copy(), scene.task.options()
    scene.reset(seed=6)
    scene.reset(seed=5)
    np.testing.assert_array_equal(scene.data.qpos, first[0])
    np.testing.assert_array_equal(scene.data.qvel, first[1])
    assert scene.task.options() == first[2]


@pytest.mark.parametrize("seed", SEEDS)
def test_start_is_clear_of_every_object(scene, seed):
    scene.reset(seed)
    robot = body_mask(scene.model, scene.robot.bodies)
    assert not touching(scene.model, scene.data, robot, ~robot)
    assert not scene.observe().success


def _prop_positions(scene):
    """World positions of every body that can move and is not the robot, (n, 3)."""
    model = scene.model
    movable = [
        b
        for b in range(1, model.nbody)
        if b not in scene.robot.bodies and (model.body_jntnum[b] > 0 or model.body_mocapid[b] >= 0)
    ]
    return scene.data.xpos[movable].copy()


@pytest.mark.parametrize("seed", SEEDS)
def test_five_seconds_at_rest_are_stable(scene, seed):
    scene.reset(seed)
    props_start = _prop_positions(scene)
    q_start = scene.arm_q
    scene.step(round(5.0 / scene.dt))
    data = scene.data
    assert np.all(np.isfinite(data.qpos))
    assert np.all(np.isfinite(data.qvel))
    assert not any(data.warning[i].number for i in range(mujoco.mjtWarning.mjNWARNING))
    # Nothing flies off or slides away, nothing sinks through what it stands on.
    assert np.max(np.linalg.norm(_prop_positions(scene) - props_start, axis=1)) < 0.005
    assert np.all(_prop_positions(scene)[:, 2] > TABLE_TOP_Z)
    assert data.ncon == 0 or data.contact.dist.min() > -0.002
    np.testing.assert_allclose(scene.arm_q, q_start, atol=1e-4)


def test_arm_in_motion_is_stable(scene):
    """The servo tracks a moving target without blowing up (joints 4-7 swing +-0.3 rad)."""
    q_start = scene.reset(seed=0)
    for k in range(500):  # 5 s at 100 Hz
        swing = np.zeros(7)
        swing[3:] = 0.3 * np.sin(2 * np.pi * 0.5 * k * 0.01)
        scene.set_arm_targets(q_start + swing)
        scene.step(5)
        assert np.all(np.isfinite(scene.data.qvel))
    assert np.max(np.abs(scene.arm_qd)) < 2.0


def test_every_rotation_target_has_a_name_by_its_place_and_the_instruction_gives_it():
    """A participant who cannot tell the colours apart is told where the circle is: each
    target has its own place name, with no colour in it, true of the board as the
    participant's camera sees it; the instruction gives it, and the colour besides."""
    places = [target.place for target in TARGETS.values()]
    assert len(set(places)) == len(places)
    scene = make_scene("rotation")
    camera = scene.model.camera("user_view").id
    eye = scene.data.cam_xpos[camera]
    right, up, back = scene.data.cam_xmat[camera].reshape(3, 3).T  # MuJoCo cameras look along -z
    seen = {}  # where each circle's centre is in the participant's image: (across, up) / depth
    for target in TARGETS.values():
        ray = np.array([BOARD_FACE_X, target.y, target.z]) - eye
        seen[target.name] = (float(ray @ right / -(ray @ back)), float(ray @ up / -(ray @ back)))
    column = 0.04  # circles this close across the image stand in one column (the columns: 0.1 apart)
    mean_height = np.mean([height for _, height in seen.values()])
    for target in TARGETS.values():
        words = set(target.place.split())
        assert not words & set(TARGETS), "no colour in the place"
        across, height = seen[target.name]
        all_across = [x for x, _ in seen.values()]
        in_column = [z for x, z in seen.values() if abs(x - across) < column]
        assert words & {"left", "middle", "right"}
        assert words & {"top", "bottom"}
        if "left" in words:
            assert across < min(all_across) + column
        if "right" in words:
            assert across > max(all_across) - column
        if "middle" in words:
            assert min(all_across) + column < across < max(all_across) - column
        if "top" in words:
            assert height == max(in_column)
            assert height > mean_height
        if "bottom" in words:
            assert height == min(in_column)
            assert height < mean_height
        instruction = make_task("rotation", target=target.name).trial_instruction()
        assert target.place in instruction
        assert target.name in instruction.replace("(", " ").replace(")", " ").split()


@pytest.mark.parametrize(
    ("name", "option", "choices"), [("rotation", "target", TARGETS), ("translation", "position", POSITIONS)]
)
def test_the_instruction_names_the_trials_target(name, option, choices):
    """The participant is told which circle to aim at, and which goalpost to pass."""
    scene = make_scene(name)
    told = set()
    for seed in range(12):
        scene.reset(seed)
        chosen = scene.task.options()[option]
        words = scene.instruction.replace(".", " ").split()
        assert chosen in words
        assert not (set(choices) - {chosen}) & set(words), "only this trial's target is named"
        told.add(chosen)
    assert told == set(choices), "each target is drawn, and named, in some trial"
