"""The view's cues, against the scene's own geometry: the pinch's drop meets the surface
straight below it, and the jaw line lights exactly while a prop is between the pads."""

import mujoco
import numpy as np
import pytest

from scenes import make_scene
from scenes.robot import FINGER_TRAVEL_M
from server.live.cues import CueFinder

BLOCK_HALF_M = 0.025
"""The practice scene's blocks are 5 cm cubes (scenes/assets/practice.xml)."""


@pytest.fixture
def practice():
    """The practice scene at the home pose, its props moved onto the floor far from the
    table, so that only the table is under the gripper."""
    scene = make_scene("practice")
    scene.reset(seed=0, noise=False)
    for index, body in enumerate(("block_red", "block_blue", "mug")):
        _place(scene, body, np.array([-1.5, 1.0 + 0.3 * index, -0.5]))
    return scene, CueFinder(scene.model)


def _place(scene, body: str, position: np.ndarray) -> None:
    """Put a free prop's centre at ``position`` (base frame), upright, and update poses."""
    address = scene.model.joint(body).qposadr[0]
    scene.data.qpos[address : address + 3] = position
    scene.data.qpos[address + 3 : address + 7] = (1.0, 0.0, 0.0, 0.0)
    mujoco.mj_forward(scene.model, scene.data)


def _table_top_z(model) -> float:
    top = model.geom("table_top")
    return float(top.pos[2] + top.size[2])


def _pinch(scene) -> np.ndarray:
    return scene.data.site_xpos[scene.robot.pinch_site].copy()


def _closing_axis(scene) -> np.ndarray:
    """The gripper's y axis: its fingers close along it (scenes/assets/gen3.xml)."""
    gripper = scene.model.body("gripper_base").id
    return scene.data.xmat[gripper].reshape(3, 3)[:, 1].copy()


def _approach_axis(scene) -> np.ndarray:
    """The gripper's z axis: from the palm toward the fingertips."""
    gripper = scene.model.body("gripper_base").id
    return scene.data.xmat[gripper].reshape(3, 3)[:, 2].copy()


@pytest.mark.parametrize("turn_rad", [0.0, 0.35, -0.5])
def test_the_drop_falls_straight_down_from_the_pinch_onto_the_table(practice, turn_rad):
    scene, finder = practice
    scene.data.qpos[scene.robot.arm_qpos[0]] += turn_rad  # joint 1 swings the arm over the table
    mujoco.mj_forward(scene.model, scene.data)
    pinch = _pinch(scene)
    cues = finder.find(scene.data)
    assert cues.drop is not None
    np.testing.assert_allclose(cues.drop[:2], pinch[:2], atol=1e-9)
    assert cues.drop[2] == pytest.approx(_table_top_z(scene.model), abs=1e-9)
    np.testing.assert_allclose(cues.drop_normal, [0.0, 0.0, 1.0], atol=1e-9)


def test_the_drop_meets_a_prop_under_the_pinch_and_the_table_once_it_is_gone(practice):
    scene, finder = practice
    pinch = _pinch(scene)
    table_z = _table_top_z(scene.model)
    _place(scene, "block_red", np.array([pinch[0] + 0.01, pinch[1] - 0.01, table_z + BLOCK_HALF_M]))
    assert finder.find(scene.data).drop[2] == pytest.approx(table_z + 2 * BLOCK_HALF_M, abs=1e-9)
    _place(scene, "block_red", np.array([pinch[0] + 0.1, pinch[1], table_z + BLOCK_HALF_M]))
    assert finder.find(scene.data).drop[2] == pytest.approx(table_z, abs=1e-9)


def test_the_jaw_line_crosses_the_pinch_from_pad_to_pad_along_the_closing_axis(practice):
    scene, finder = practice
    ends = finder.find(scene.data).jaw_ends
    np.testing.assert_allclose(ends.mean(axis=0), _pinch(scene), atol=2e-4)
    along = ends[1] - ends[0]
    assert np.linalg.norm(along) == pytest.approx(2 * FINGER_TRAVEL_M, abs=1e-3), "open: 85 mm"
    assert abs(along @ _closing_axis(scene)) == pytest.approx(np.linalg.norm(along), rel=1e-6)


def test_the_jaw_line_lights_exactly_while_a_prop_is_between_the_pads(practice):
    scene, finder = practice
    pinch, approach, closing = _pinch(scene), _approach_axis(scene), _closing_axis(scene)
    block = scene.model.body("block_red").id
    assert not finder.find(scene.data).between, "nothing between the open pads"

    _place(scene, "block_red", pinch)
    cues = finder.find(scene.data)
    assert cues.between
    assert cues.held_body == block
    _place(scene, "block_red", pinch + 0.012 * closing - 0.01 * approach)  # off the middle, still between
    assert finder.find(scene.data).between

    # The pads reach 15 mm past the pinch and 25 mm back from it (gen3.xml): a 5 cm block
    # whose near face is beyond either end, or beside the pads, is not between them.
    for outside in (0.045 * approach, -0.06 * approach, 0.08 * closing):
        _place(scene, "block_red", pinch + outside)
        assert not finder.find(scene.data).between, f"the block moved by {outside} is not between"


def test_a_held_prop_is_no_surface_for_the_drop(practice):
    """The drop says where the held object would go: through it, onto the table."""
    scene, finder = practice
    _place(scene, "block_red", _pinch(scene))
    cues = finder.find(scene.data)
    assert cues.between
    assert cues.drop[2] == pytest.approx(_table_top_z(scene.model), abs=1e-9)
