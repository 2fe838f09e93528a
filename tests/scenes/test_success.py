"""Each task's success test, true and false on constructed states."""

import mujoco
import numpy as np
import pytest

from controllers import Kinematics
from controllers.pose_ik import solve_pose
from scenes import make_scene
from scenes.tasks.cereal import PARTICLE_COUNT
from scenes.tasks.rotation import BOARD_FACE_X, DWELL_S, TARGET_RADIUS_M, TARGET_THICKNESS_M, TARGETS
from scenes.tasks.translation import POSITIONS


def _forward(scene):
    mujoco.mj_forward(scene.model, scene.data)


def _advance_clock(scene, seconds, step_s=0.01):
    """Observe at the control rate while simulated time passes, with nothing moving."""
    status = scene.observe()
    for _ in range(round(seconds / step_s)):
        scene.data.time += step_s
        status = scene.observe()
    return status


def _rotation_towards(direction):
    """A tool rotation (3, 3) whose z axis is ``direction``, x axis horizontal."""
    z = direction / np.linalg.norm(direction)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _place_pinch(scene, position, rotation):
    """Put the arm (kinematically) where the pinch point has this pose."""
    q = solve_pose(Kinematics(), "pinch", np.asarray(position), rotation, scene.arm_q)
    scene.data.qpos[scene.robot.arm_qpos] = q
    _forward(scene)


# --- banana -----------------------------------------------------------------


def _place_free_body(scene, joint, position, velocity=(0.0, 0.0, 0.0)):
    model, data = scene.model, scene.data
    adr, dof = model.joint(joint).qposadr[0], model.joint(joint).dofadr[0]
    data.qpos[adr : adr + 3] = position
    data.qpos[adr + 3 : adr + 7] = (1, 0, 0, 0)
    data.qvel[dof : dof + 6] = (*velocity, 0, 0, 0)
    _forward(scene)


def test_banana_resting_in_the_bowl_is_success():
    scene = make_scene("banana")
    bowl = scene.task.bowl
    assert not scene.observe().success
    _place_free_body(scene, "banana", (*bowl.center_xy, bowl.inner_bottom_z + 0.025))
    scene.step(750)  # it drops 7 mm and comes to rest
    status = scene.observe()
    assert status.progress["banana_in_bowl"]
    assert status.success


def test_banana_moving_through_the_bowl_is_not_success():
    scene = make_scene("banana")
    bowl = scene.task.bowl
    _place_free_body(scene, "banana", (*bowl.center_xy, bowl.inner_bottom_z + 0.025), velocity=(0.3, 0, 0))
    status = scene.observe()
    assert status.progress["banana_in_bowl"]
    assert not status.success


def test_banana_beside_the_bowl_is_not_success():
    scene = make_scene("banana")
    bowl = scene.task.bowl
    beside = (bowl.center_xy[0] + bowl.inner_radius + 0.06, bowl.center_xy[1], 0.13)
    _place_free_body(scene, "banana", beside)
    scene.step(750)
    assert not scene.observe().success


# --- cereal -----------------------------------------------------------------


def _pour(scene, count):
    """Move ``count`` particles into the bowl (in a loose pile) and let them settle."""
    model, data = scene.model, scene.data
    bowl = scene.task.bowl
    for i in range(count):
        body = model.body(f"cereal_{i}")
        ring, angle = 0.02 + 0.02 * (i % 3), 2 * np.pi * i / 7
        target = np.array(
            [
                bowl.center_xy[0] + ring * np.cos(angle),
                bowl.center_xy[1] + ring * np.sin(angle),
                bowl.inner_bottom_z + 0.01 + 0.016 * (i // 7),
            ]
        )
        adr = model.joint(f"cereal_{i}_x").qposadr[0]
        data.qpos[adr : adr + 3] = target - body.pos  # slide joints: offsets from the body's start
    _forward(scene)
    scene.step(500)


@pytest.mark.parametrize(
    ("count", "fraction", "expected"), [(20, 0.5, True), (19, 0.5, False), (29, 0.75, False)]
)
def test_cereal_success_is_the_fraction_in_the_bowl(count, fraction, expected):
    scene = make_scene("cereal", success_fraction=fraction)
    assert not scene.observe().success
    _pour(scene, count)
    status = scene.observe()
    assert status.progress["particles_in_bowl"] == count
    assert status.progress["particles_in_box"] == PARTICLE_COUNT - count
    assert status.success is expected


def test_cereal_on_the_table_is_spilled_not_poured():
    scene = make_scene("cereal")
    model, data = scene.model, scene.data
    body = model.body("cereal_0")
    adr = model.joint("cereal_0_x").qposadr[0]
    data.qpos[adr : adr + 3] = np.array([0.35, 0.0, 0.11]) - body.pos
    _forward(scene)
    progress = scene.observe().progress
    assert progress["particles_spilled"] == 1
    assert progress["particles_in_bowl"] == 0


# --- cabinet ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("angle_deg", "expected"), [(0.0, False), (10.0, False), (89.5, False), (90.5, True), (118.0, True)]
)
def test_cabinet_is_done_at_90_degrees(angle_deg, expected):
    scene = make_scene("cabinet")
    scene.data.qpos[scene.model.joint("door_hinge").qposadr[0]] = np.deg2rad(angle_deg)
    _forward(scene)
    status = scene.observe()
    assert status.progress["door_angle_deg"] == pytest.approx(angle_deg)
    assert status.success is expected


def test_cabinet_door_starts_closed_and_stays_where_it_is_left():
    """The paper's task: open the door "90 degrees or greater with respect to the closed
    position", from closed (its participants had to open it far enough for the
    gripper to fit in the gap)."""
    scene = make_scene("cabinet")
    for seed in (0, 1):
        scene.reset(seed)
        assert scene.observe().progress["door_angle_deg"] == pytest.approx(0.0, abs=0.1)
    scene.data.qpos[scene.model.joint("door_hinge").qposadr[0]] = np.deg2rad(60.0)
    _forward(scene)
    scene.step(1000)
    assert scene.observe().progress["door_angle_deg"] == pytest.approx(60.0, abs=0.5)


# --- rotation ---------------------------------------------------------------


def _aim_laser(scene, board_point):
    emitter = scene.model.site("laser_emitter").id
    pinch = scene.site_pos(scene.robot.pinch_site)
    # The emitter sits on the tool z axis, so aiming the pinch frame aims the beam.
    _place_pinch(scene, pinch, _rotation_towards(np.asarray(board_point) - pinch))
    return scene.data.site_xpos[emitter]


def _target_point(target, offset=(0.0, 0.0)):
    """A point on the face of a target disc."""
    return np.array([BOARD_FACE_X - TARGET_THICKNESS_M, target.y + offset[0], target.z + offset[1]])


def test_rotation_dot_held_in_the_target_for_a_second_is_success():
    scene = make_scene("rotation", target="green")
    _aim_laser(scene, _target_point(TARGETS["green"], (0.01, -0.01)))
    status = scene.observe()
    assert status.progress["dot_to_target_m"] == pytest.approx(np.hypot(0.01, 0.01), abs=1e-6)
    assert not _advance_clock(scene, DWELL_S - 0.05).success
    assert _advance_clock(scene, 0.1).success


def test_rotation_dwell_must_be_continuous():
    scene = make_scene("rotation", target="red")
    target = TARGETS["red"]
    _aim_laser(scene, _target_point(target))
    _advance_clock(scene, 0.7)
    _aim_laser(scene, _target_point(target, (TARGET_RADIUS_M + 0.01, 0.0)))
    assert scene.observe().progress["dwell_s"] == 0.0
    _aim_laser(scene, _target_point(target))
    assert not _advance_clock(scene, 0.7).success


def test_rotation_dot_on_another_target_is_not_success():
    scene = make_scene("rotation", target="red")
    _aim_laser(scene, _target_point(TARGETS["blue"]))
    assert not _advance_clock(scene, 2 * DWELL_S).success


def test_rotation_targets_are_drawn_by_seed():
    scene = make_scene("rotation")
    drawn = {scene.reset(seed) is not None and scene.task.options()["target"] for seed in range(30)}
    assert drawn == set(TARGETS)


# --- translation ------------------------------------------------------------


def _goalpost_point(position_name, local):
    """Base-frame point at ``local`` (3,) in the goalpost frame."""
    position = POSITIONS[position_name]
    heading = np.deg2rad(position.heading_deg)
    along = np.array([np.cos(heading), np.sin(heading), 0.0])
    across = np.array([-np.sin(heading), np.cos(heading), 0.0])
    return (
        np.asarray(position.center) + local[0] * along + local[1] * across + local[2] * np.array([0, 0, 1.0])
    )


def _through(scene, position_name, lateral, vertical=0.0, depths=(-0.03, 0.03)):
    heading = np.deg2rad(POSITIONS[position_name].heading_deg)
    aligned = _rotation_towards(np.array([np.cos(heading), np.sin(heading), 0.0]))
    statuses = []
    for depth in depths:
        _place_pinch(scene, _goalpost_point(position_name, (depth, lateral, vertical)), aligned)
        statuses.append(scene.observe())
    return statuses


@pytest.mark.parametrize("position", POSITIONS)
def test_translation_pinch_through_the_opening_is_success(position):
    scene = make_scene("translation", position=position)
    before, after = _through(scene, position, lateral=0.0)
    assert not before.success
    assert after.success


@pytest.mark.parametrize(("lateral", "vertical"), [(0.2, 0.0), (0.0, 0.15)])
def test_translation_crossing_outside_the_opening_is_not_success(lateral, vertical):
    scene = make_scene("translation", position="right")
    assert not any(s.success for s in _through(scene, "right", lateral, vertical))


def test_translation_backwards_through_the_opening_is_not_success():
    scene = make_scene("translation", position="left")
    assert not any(s.success for s in _through(scene, "left", 0.0, depths=(0.06, 0.03, -0.03)))


def test_translation_counts_each_touch_of_the_goalpost():
    scene = make_scene("translation", position="left")
    # Pinch against the left post's inner face, in the middle of its depth.
    inside_post = scene.task.half_width + 0.005
    statuses = _through(scene, "left", lateral=inside_post, depths=(0.0,))
    assert statuses[0].progress["touching_goalpost"]
    for _ in range(5):  # ticks of the same touch
        still = scene.observe()
        assert still.progress["touching_goalpost"]
        assert still.progress["goalpost_touches"] == 1
    _through(scene, "left", lateral=0.0, depths=(-0.15,))
    last = _through(scene, "left", lateral=inside_post, depths=(0.0,))[0]
    assert last.progress["goalpost_touches"] == 2


def test_translation_positions_are_drawn_by_seed():
    scene = make_scene("translation")
    drawn = {scene.reset(seed) is not None and scene.task.options()["position"] for seed in range(20)}
    assert drawn == set(POSITIONS)
