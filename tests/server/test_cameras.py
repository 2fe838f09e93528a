"""The 3D view's cameras (server/live/cameras.py): where they are, against the kitchen's
MJCF, and the main view's bounds."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from scenes.registry import make_scene
from server.live.cameras import (
    ABOVE,
    TABLE_TOP_CENTRE,
    TABLE_TOP_HALF,
    clamp,
    clamp_fov,
    seat,
    seat_bounds,
    upright,
)

SCENE = make_scene("banana")
SEAT = seat(SCENE.model, SCENE.data)
BOUNDS = seat_bounds(SEAT)
coordinate = st.floats(-5.0, 5.0, allow_nan=False)
point = st.tuples(coordinate, coordinate, coordinate).map(np.array)


def test_the_table_constants_are_the_kitchens_table_top():
    top = SCENE.model.geom("table_top")
    position, half = SCENE.data.geom_xpos[top.id], top.size
    np.testing.assert_allclose(TABLE_TOP_CENTRE, [position[0], position[1], position[2] + half[2]], atol=1e-9)
    np.testing.assert_allclose(TABLE_TOP_HALF, half[:2], atol=1e-9)


def test_the_view_from_above_looks_straight_down_with_the_far_side_up():
    down = np.subtract(ABOVE.look_at, ABOVE.position)
    assert down[0] == down[1] == 0
    assert down[2] < 0
    assert ABOVE.up == (1.0, 0.0, 0.0), "+x, away from the seat (at +y, looking along +x)"
    assert SEAT.position[0] < ABOVE.look_at[0], "the seat is on the near side"


def test_the_seat_is_within_its_bounds():
    position, look_at = clamp(BOUNDS, np.array(SEAT.position), np.array(SEAT.look_at))
    np.testing.assert_allclose(position, SEAT.position, atol=1e-12)
    np.testing.assert_allclose(look_at, SEAT.look_at, atol=1e-12)


def _within(position, look_at):
    offset = position - look_at
    distance = np.linalg.norm(offset)
    elevation = math.asin(offset[2] / distance)
    turn = (math.atan2(offset[1], offset[0]) - BOUNDS.azimuth_rad + math.pi) % (2 * math.pi) - math.pi
    eps = 1e-9
    return (
        np.all(look_at >= np.array(BOUNDS.target_min) - eps)
        and np.all(look_at <= np.array(BOUNDS.target_max) + eps)
        and BOUNDS.min_distance_m - eps <= distance <= BOUNDS.max_distance_m + eps
        and BOUNDS.min_elevation_rad - eps <= elevation <= BOUNDS.max_elevation_rad + eps
        and abs(turn) <= BOUNDS.max_turn_rad + eps
    )


@given(point, point)
def test_any_camera_is_put_within_the_bounds_and_a_camera_within_stays(position, look_at):
    kept_position, kept_look_at = clamp(BOUNDS, position, look_at)
    assert _within(kept_position, kept_look_at), "over the table, near enough, above it, on the seat's side"
    again = clamp(BOUNDS, kept_position, kept_look_at)
    np.testing.assert_allclose(again[0], kept_position, atol=1e-9)
    np.testing.assert_allclose(again[1], kept_look_at, atol=1e-9)


def test_a_camera_behind_the_robot_or_under_the_table_is_brought_back():
    behind = np.array([2.5, -0.2, 0.6])  # the far side of the table: the stick would be mirrored
    position, _ = clamp(BOUNDS, behind, np.array(SEAT.look_at))
    assert position[0] < SEAT.look_at[0] + 0.5, "back towards the seat's side"
    under = np.array([SEAT.position[0], SEAT.position[1], -0.5])
    position, look_at = clamp(BOUNDS, under, np.array(SEAT.look_at))
    assert position[2] > look_at[2], "above the look-at point, over the table top"


@given(point, point, st.sampled_from([math.nan, math.inf, -math.inf]), st.integers(0, 5))
def test_a_camera_that_is_not_finite_goes_back_to_the_seat(position, look_at, bad, index):
    """No pose to keep: the seat's, never NaN (viser refuses to set a pose that is not finite)."""
    pose = [position.copy(), look_at.copy()]
    pose[index // 3][index % 3] = bad
    kept_position, kept_look_at = clamp(BOUNDS, *pose)
    np.testing.assert_array_equal(kept_position, SEAT.position)
    np.testing.assert_array_equal(kept_look_at, SEAT.look_at)


def test_the_field_of_view_stays_near_the_seats_and_up_stays_up():
    for asked in (3.1, 1e-6, math.nan, -1.0):
        kept = clamp_fov(BOUNDS, asked)
        assert 0.5 * SEAT.fov_rad <= kept <= 1.5 * SEAT.fov_rad, "no telescope, no fish-eye"
    assert clamp_fov(BOUNDS, SEAT.fov_rad) == SEAT.fov_rad, "the seat's own is kept"
    assert upright(BOUNDS, np.array(SEAT.up))
    assert upright(BOUNDS, np.array([0.0, 0.0, 2.0])), "a direction, whatever its length"
    for tilted in ([0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.1, 0.0, 1.0], [0.0, 0.0, 0.0], [math.nan, 0.0, 1.0]):
        assert not upright(BOUNDS, np.array(tilted)), tilted
