"""Where the 3D view's cameras are, and how far a participant may move the main one.

Two views, the same for every system and scene (docs/architecture.md, "The 3D view";
a study trial's draws no guide arrows of its system: server/live/loop.py):

- **The seat** (:func:`seat`), the main view: the kitchen's ``user_view`` camera, the
  eyes of a user seated beside the arm (scenes/assets/kitchen.xml), as the paper's
  participants were "seated in a kitchen workspace" beside the real arm. The stick's directions
  are the seat's (forward: away from the participant), so the main view starts there
  and stays on the participant's side of the table (:data:`SEAT_BOUNDS`).
- **Above** (:data:`ABOVE`), the second view: straight down onto the middle of the
  table, the far side at the top and the participant's right on the right, as seen
  from the seat. From the seat, a gripper that looks "above the apple" can be
  centimetres off along the line of sight (issue 18); from above, that error is in
  plain view, and the arm, which reaches out from the side, covers little of the
  table (a side view would be blocked by the arm's own links more often).

The main view may be orbited and zoomed within :data:`SEAT_BOUNDS`: the point it looks
at stays over the table, its distance and height stay where the table fills the view,
and it stays on the seat's side. viser's client keeps the zoom within the distances
itself (per client: :func:`bound_views`); everything else the session's viser server
enforces when the client reports its camera (:func:`clamp`): a camera outside the
bounds is put back at the nearest pose inside them, one that is not finite at the
seat; its field of view is kept near the seat's (:func:`clamp_fov`) and its up
direction the seat's (:func:`upright`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from urllib.parse import urlencode

import mujoco
import numpy as np
import viser

SEAT_CAMERA = "user_view"
"""The MuJoCo camera of the participant's seat (scenes/assets/kitchen.xml)."""
TABLE_TOP_CENTRE = (0.62, 0.0, 0.10)
"""The middle of the table's top surface, base frame [m] (kitchen.xml: ``table_top`` at
z 0.08 with half-height 0.02; tests/server/test_cameras.py checks it)."""
TABLE_TOP_HALF = (0.35, 0.6)
"""The table top's half-extents along x and y [m] (kitchen.xml ``table_top``)."""
ABOVE_HEIGHT_M = 1.0
"""The second view's height over the table top [m]: with a 60° field of view the table
top (x 0.27 … 0.97 m, y ±0.6 m) fits a 4 : 3 inset, and the camera is above the arm's
highest link in its working poses."""


@dataclass(frozen=True)
class Seat:
    """A camera pose, base frame: ``position`` and ``look_at`` [m], ``up`` (unit), and the
    vertical field of view ``fov_rad``."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float]
    fov_rad: float

    def as_record(self) -> dict[str, object]:
        """For a trial's log: the pose in mm and degrees (enough to say where it was)."""
        return {
            "position_m": [round(v, 3) for v in self.position],
            "look_at_m": [round(v, 3) for v in self.look_at],
            "up": [round(v, 3) for v in self.up],
            "fov_deg": round(math.degrees(self.fov_rad), 1),
        }

    def client_query(self) -> str:
        """viser's client URL parameters that start a client's camera here (they take
        priority over the server's initial camera)."""
        vector = ",".join
        return urlencode(
            {
                "initialCameraPosition": vector(f"{v:g}" for v in self.position),
                "initialCameraLookAt": vector(f"{v:g}" for v in self.look_at),
                "initialCameraUp": vector(f"{v:g}" for v in self.up),
            }
        )


ABOVE = Seat(
    position=(TABLE_TOP_CENTRE[0], TABLE_TOP_CENTRE[1], TABLE_TOP_CENTRE[2] + ABOVE_HEIGHT_M),
    look_at=TABLE_TOP_CENTRE,
    up=(1.0, 0.0, 0.0),  # the far side of the table (+x, away from the seat) at the top
    fov_rad=math.radians(60.0),
)
"""The second view: straight down onto the middle of the table."""


@dataclass(frozen=True)
class ViewBounds:
    """Where the main view may go: its look-at point within ``target_min`` … ``target_max``
    (base frame [m]); the camera ``min_distance_m`` … ``max_distance_m`` from it, at an
    elevation (above the horizontal through the look-at point) of ``min_elevation_rad``
    … ``max_elevation_rad``, and at most ``max_turn_rad`` round (about the vertical)
    from ``azimuth_rad``, the seat's direction seen from the look-at point."""

    target_min: tuple[float, float, float]
    target_max: tuple[float, float, float]
    min_distance_m: float
    max_distance_m: float
    min_elevation_rad: float
    max_elevation_rad: float
    azimuth_rad: float
    max_turn_rad: float
    seat: Seat
    """Where a camera goes that has no pose to keep (one not finite)."""
    min_fov_rad: float
    max_fov_rad: float


MIN_DISTANCE_M = 0.35
"""Closest zoom [m]: the gripper's jaws fill about a third of the view."""
MAX_DISTANCE_M = 2.0
"""Farthest zoom [m]: the whole table still fills half of the view's width."""
TARGET_ABOVE_M = 0.5
"""The look-at point may rise this far above the table top [m] (the arm's working height)."""
MIN_ELEVATION_RAD = math.radians(10.0)
"""Lowest camera: 10° above the table's plane, never below the table top."""
MAX_ELEVATION_RAD = math.radians(80.0)
"""Highest camera: 80°, short of straight down, where orbiting about the vertical spins
the picture on itself."""
MAX_TURN_RAD = math.radians(60.0)
"""How far round the table the main view may orbit from the seat: 60° either way keeps
the participant on their side, where the stick's forward is still away from them."""
FOV_RANGE = (0.5, 1.5)
"""The main view's field of view stays within these factors of the seat's (viser's client
never changes it itself: a reported one outside is a client that was told another, by a
URL or by hand; at half the seat's the view is a telescope, at 1.5 times a fish-eye)."""
UP_TOLERANCE = 1e-3
"""An up direction within this of the seat's (+z), as unit vectors, is the seat's."""


def seat(model: mujoco.MjModel, data: mujoco.MjData) -> Seat:
    """The participant's seat: the scene's ``user_view`` camera, looking at (and orbiting
    about) the body it targets, over the table's task area."""
    mujoco.mj_forward(model, data)
    camera_id = model.camera(SEAT_CAMERA).id
    position = data.cam_xpos[camera_id]
    look_at = data.xpos[model.cam_targetbodyid[camera_id]]
    return Seat(
        position=_triple(position),
        look_at=_triple(look_at),
        up=(0.0, 0.0, 1.0),
        fov_rad=float(np.radians(model.cam_fovy[camera_id])),
    )


def seat_bounds(main: Seat) -> ViewBounds:
    """The main view's bounds about ``main``: the look-at point over the table top."""
    (cx, cy, top), (hx, hy) = TABLE_TOP_CENTRE, TABLE_TOP_HALF
    offset = np.subtract(main.position, main.look_at)
    return ViewBounds(
        target_min=(cx - hx, cy - hy, top),
        target_max=(cx + hx, cy + hy, top + TARGET_ABOVE_M),
        min_distance_m=MIN_DISTANCE_M,
        max_distance_m=MAX_DISTANCE_M,
        min_elevation_rad=MIN_ELEVATION_RAD,
        max_elevation_rad=MAX_ELEVATION_RAD,
        azimuth_rad=math.atan2(offset[1], offset[0]),
        max_turn_rad=MAX_TURN_RAD,
        seat=main,
        min_fov_rad=FOV_RANGE[0] * main.fov_rad,
        max_fov_rad=FOV_RANGE[1] * main.fov_rad,
    )


def clamp(bounds: ViewBounds, position: np.ndarray, look_at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pose within ``bounds`` nearest to ``position`` and ``look_at`` (each (3,), base
    frame [m]): the look-at point clamped into its box, then the camera's distance,
    elevation and turn from it clamped (a pose within the bounds comes back as it was).
    A pose that is not finite has nothing to keep: it is sent back to the seat."""
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(look_at))):
        return np.array(bounds.seat.position), np.array(bounds.seat.look_at)
    target = np.clip(look_at, bounds.target_min, bounds.target_max)
    offset = np.asarray(position, dtype=float) - target
    distance = float(np.linalg.norm(offset))
    if distance == 0.0:  # no direction to keep: the seat's, at the nearest distance
        offset, distance = _direction(bounds.azimuth_rad, bounds.min_elevation_rad), bounds.min_distance_m
    elevation = math.asin(max(-1.0, min(1.0, offset[2] / distance)))
    turn = _wrapped(math.atan2(offset[1], offset[0]) - bounds.azimuth_rad)
    distance = min(max(distance, bounds.min_distance_m), bounds.max_distance_m)
    elevation = min(max(elevation, bounds.min_elevation_rad), bounds.max_elevation_rad)
    turn = min(max(turn, -bounds.max_turn_rad), bounds.max_turn_rad)
    return target + distance * _direction(bounds.azimuth_rad + turn, elevation), target


def clamp_fov(bounds: ViewBounds, fov_rad: float) -> float:
    """The field of view within ``bounds`` nearest to ``fov_rad`` (the seat's if not finite)."""
    if not math.isfinite(fov_rad):
        return bounds.seat.fov_rad
    return min(max(fov_rad, bounds.min_fov_rad), bounds.max_fov_rad)


def upright(bounds: ViewBounds, up: np.ndarray) -> bool:
    """Whether ``up`` (3,) is the seat's up direction (+z), within UP_TOLERANCE."""
    length = float(np.linalg.norm(up))
    if not math.isfinite(length) or length == 0.0:
        return False
    return float(np.abs(np.asarray(up) / length - bounds.seat.up).max()) <= UP_TOLERANCE


CORRECTION_M = 1e-3
"""A camera reported within this of the bounds is left alone [m] (the client's own
rounding must not make the server answer every report)."""


def bound_views(server: viser.ViserServer, main: Seat) -> None:
    """Start every client of ``server`` at ``main`` and keep the ones that report their
    camera within :func:`seat_bounds` of it, with ``main``'s up direction and a field
    of view near its own (a view-only relay that passes no camera,
    the second view's, is never corrected: server/webapp/routes/viewer.py).

    A client reports its camera before it has taken the server's start (three.js's
    default pose, far outside the bounds): until a client's camera has been within the
    bounds once, a camera outside them is sent to ``main`` itself, not to the nearest
    pose within them (which would leave the view somewhere the server never chose)."""
    initial = server.initial_camera
    initial.position = main.position
    initial.look_at = main.look_at
    initial.up = main.up
    initial.fov = main.fov_rad
    bounds = seat_bounds(main)

    @server.on_client_connect
    def _bound(client: viser.ClientHandle) -> None:
        client.camera.max_orbit_distance = bounds.max_distance_m
        client.camera.min_orbit_distance = bounds.min_distance_m
        started = False  # its camera has been within the bounds

        @client.camera.on_update
        def _keep_within(camera: viser.CameraHandle) -> None:
            nonlocal started
            position, look_at = camera.position, camera.look_at
            finite = bool(np.all(np.isfinite(position)) and np.all(np.isfinite(look_at)))
            kept_position, kept_look_at = clamp(bounds, position, look_at)
            kept_fov = clamp_fov(bounds, camera.fov)
            level = upright(bounds, camera.up_direction)
            moved = max(np.abs(kept_position - position).max(), np.abs(kept_look_at - look_at).max())
            if finite and moved <= CORRECTION_M and level and kept_fov == camera.fov:
                started = True
                return
            if not finite:
                _forget_pose(camera, main)
            with client.atomic():
                if not started or not finite:
                    kept_position, kept_look_at = np.array(main.position), np.array(main.look_at)
                camera.position = kept_position  # moves the look-at point with it
                camera.look_at = kept_look_at
                # Only what is wrong: viser's client takes an up direction it is sent as
                # where its "Reset View" returns to, so that sent with every correction
                # (of a drag past the bounds) made Reset View return to the drag's end.
                if not level:
                    camera.up_direction = main.up
                if kept_fov != camera.fov:
                    camera.fov = kept_fov


def _forget_pose(camera: viser.CameraHandle, main: Seat) -> None:
    """Replace a camera's reported pose that is not finite with one that is (the seat's,
    reversed, up down), so that setting the seat's pose is sent in full: viser 1.1.1's
    setters start from the pose they hold (a position moves the look-at point by the
    same offset) and refuse a pose that is not finite."""
    state = camera._state
    state.position = np.array(main.look_at, dtype=float)
    state.look_at = np.array(main.position, dtype=float)
    state.up_direction = -np.array(main.up, dtype=float)


def _direction(azimuth_rad: float, elevation_rad: float) -> np.ndarray:
    return np.array(
        [
            math.cos(elevation_rad) * math.cos(azimuth_rad),
            math.cos(elevation_rad) * math.sin(azimuth_rad),
            math.sin(elevation_rad),
        ]
    )


def _wrapped(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


def _triple(vector: np.ndarray) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in vector)
    return (x, y, z)
