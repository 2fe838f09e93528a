"""What each task scene asks of a simulated arm (:class:`~server.demo.motion.Motion`):
the waypoints from where its props stand after the trial's reset, the tool's turn,
the grip, and the task's progress over the trial in the fields the scene reports
(scenes/tasks/*.py: ``TaskStatus.progress``).

Progress is made to agree with the log's outcome: the quantity that decides success
reaches its threshold at the last tick of a successful trial, and not before.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from scenes import Scene
from scenes.kitchen import TABLE_TOP_Z
from scenes.tasks.cabinet import CLOSED_DEG
from scenes.tasks.cereal import PARTICLE_COUNT
from scenes.tasks.rotation import DWELL_S, TARGET_RADIUS_M
from server.demo.motion import Motion, Trajectory, Waypoint

Z = np.array([0.0, 0.0, 1.0])
X = np.array([1.0, 0.0, 0.0])
APPROACH_M = 0.10
"""How far above a thing the gripper comes before it goes down to grasp it [m]."""


def motion_for(task: str, scene: Scene, options: dict[str, Any]) -> Motion:
    """The motion of ``task`` in ``scene`` (reset for this trial); a task without one
    of its own is done by turning the tool on the spot."""
    make = MOTIONS.get(task)
    if make is None:
        return Motion([], 0.3, Z, 0.5, _unchanged)
    return make(scene, options)


def _body(scene: Scene, name: str) -> np.ndarray:
    """Where body ``name`` is now [m, base frame]."""
    return np.array(scene.data.xpos[scene.model.body(name).id])


def _pick_and_place(
    thing: np.ndarray, place: np.ndarray, *, grasp_m: float, lift_m: float, over_m: float, release_m: float
) -> list[Waypoint]:
    """Above ``thing``, down to grasp it, lift it, over ``place``, down and let go
    (heights [m] above each body's origin)."""
    return [
        Waypoint(thing + APPROACH_M * Z),
        Waypoint(thing + grasp_m * Z, "close"),
        Waypoint(thing + lift_m * Z),
        Waypoint(place + over_m * Z),
        Waypoint(place + release_m * Z, "open"),
    ]


def _unchanged(trajectory: Trajectory) -> list[dict[str, Any]]:
    start = dict(trajectory.start["progress"])
    return [start] * len(trajectory.t)


def _banana(scene: Scene, options: dict[str, Any]) -> Motion:
    banana, bowl = _body(scene, "banana"), _body(scene, "target_bowl")
    waypoints = _pick_and_place(banana, bowl, grasp_m=0.02, lift_m=0.16, over_m=0.18, release_m=0.10)

    def progress(trial: Trajectory) -> list[dict[str, Any]]:
        held = trial.holding
        released = (trial.gripper_command < 0.5) & (np.cumsum(held) > 0)
        carried = trial.pinch_pos - 0.02 * Z
        position = np.where(held[:, None], carried, banana[None, :])
        position = np.where(released[:, None], bowl + 0.03 * Z, position)
        to_bowl = np.linalg.norm(position[:, :2] - bowl[None, :2], axis=1)
        in_bowl = released & trial.success.any()
        return [
            {
                "banana_to_bowl_m": d,
                "banana_height_m": h,
                "banana_in_bowl": b,
                "banana_touched_by_gripper": touched,
            }
            for d, h, b, touched in zip(
                to_bowl.tolist(),
                (position[:, 2] - TABLE_TOP_Z).tolist(),
                in_bowl.tolist(),
                held.tolist(),
                strict=True,
            )
        ]

    return Motion(waypoints, 0.5, Z, 0.55, progress, settle_s=0.6, end_mode="translation")


def _cereal(scene: Scene, options: dict[str, Any]) -> Motion:
    box, bowl = _body(scene, "cereal_box"), _body(scene, "target_bowl")
    needed = int(np.ceil(float(options.get("success_fraction", 0.5)) * PARTICLE_COUNT))
    waypoints = [
        Waypoint(box - 0.14 * X),
        Waypoint(box - 0.05 * X, "close"),
        Waypoint(box - 0.22 * X - 0.05 * Z),
        Waypoint(bowl + 0.28 * Z),
    ]

    def progress(trial: Trajectory) -> list[dict[str, Any]]:
        poured = np.clip((trial.turned - 0.6) / 0.4, 0.0, 1.0) * (trial.along >= 0.99)
        in_bowl = np.floor(needed * poured + 1e-9).astype(int)
        if not trial.success[-1]:
            in_bowl = np.minimum(in_bowl, needed - 1)
        spilled = np.minimum((poured > 0.2).astype(int) * 2, PARTICLE_COUNT - in_bowl)
        height = np.where(trial.holding, trial.pinch_pos[:, 2], box[2]) - TABLE_TOP_Z
        return [
            {
                "particles_in_bowl": b,
                "particles_in_box": PARTICLE_COUNT - b - s,
                "particles_spilled": s,
                "fraction_in_bowl": b / PARTICLE_COUNT,
                "box_height_m": h,
            }
            for b, s, h in zip(in_bowl.tolist(), spilled.tolist(), height.tolist(), strict=True)
        ]

    return Motion(waypoints, 1.8, X, 0.4, progress, end_mode="rotation")


def _cabinet(scene: Scene, options: dict[str, Any]) -> Motion:
    door = _body(scene, "door")
    open_deg = float(options.get("open_angle_deg", 90.0))
    handle = door + np.array([-0.04, 0.06, 0.0])
    waypoints = [
        Waypoint(handle - 0.10 * X),
        Waypoint(handle, "close"),
        Waypoint(handle + np.array([-0.12, 0.10, 0.0])),
        Waypoint(handle + np.array([-0.18, 0.24, 0.0])),
    ]

    def progress(trial: Trajectory) -> list[dict[str, Any]]:
        start = float(trial.start["progress"].get("door_angle_deg", CLOSED_DEG))
        grasped = np.cumsum(trial.holding) > 0
        first = int(np.argmax(grasped)) if grasped.any() else len(trial.t)
        share = np.zeros(len(trial.t))
        if first < len(trial.t):
            base = trial.along[first]
            share[first:] = (trial.along[first:] - base) / max(1.0 - base, 1e-9)
        angle = start + (open_deg - start) * np.clip(share, 0.0, 1.0)
        if not trial.success[-1]:
            angle = np.minimum(angle, open_deg - 0.5)
        return [{"door_angle_deg": a} for a in angle.tolist()]

    return Motion(waypoints, 0.4, Z, 0.6, progress, end_mode="translation")


def _practice(scene: Scene, options: dict[str, Any]) -> Motion:
    red, blue = _body(scene, "block_red"), _body(scene, "block_blue")
    waypoints = _pick_and_place(red, blue, grasp_m=0.01, lift_m=0.15, over_m=0.12, release_m=0.06)

    def progress(trial: Trajectory) -> list[dict[str, Any]]:
        height = (trial.pinch_pos[:, 2] - TABLE_TOP_Z).tolist()
        lifted = (trial.holding & (trial.pinch_pos[:, 2] > red[2] + 0.03)).astype(int).tolist()
        return [{"pinch_height_m": h, "props_lifted": p} for h, p in zip(height, lifted, strict=True)]

    return Motion(waypoints, 0.6, Z, 0.5, progress)


def _rotation(scene: Scene, options: dict[str, Any]) -> Motion:
    """The laser's dot moves onto the target while the tool turns, then dwells there."""

    def progress(trial: Trajectory) -> list[dict[str, Any]]:
        start = float(trial.start["progress"].get("dot_to_target_m", 0.15))
        holding_at = len(trial.t) - round(DWELL_S / 0.01) - 1
        distance = start + (1.05 * TARGET_RADIUS_M - start) * trial.turned
        dwell = np.zeros(len(trial.t))
        if trial.success[-1]:
            distance[holding_at:] = 0.6 * TARGET_RADIUS_M
            dwell[holding_at:] = trial.t[holding_at:] - trial.t[holding_at]
        return [
            {"dot_on_board": True, "dot_to_target_m": d, "dwell_s": w}
            for d, w in zip(distance.tolist(), dwell.tolist(), strict=True)
        ]

    return Motion([], 0.35, np.array([0.0, 1.0, 0.3]), 0.5, progress, settle_s=DWELL_S + 0.01)


def _translation(scene: Scene, options: dict[str, Any]) -> Motion:
    opening = _body(scene, "goalpost")
    waypoints = [Waypoint(opening - 0.15 * X), Waypoint(opening + 0.03 * X)]

    def progress(trial: Trajectory) -> list[dict[str, Any]]:
        to_opening = np.linalg.norm(trial.pinch_pos - opening[None, :], axis=1)
        depth = trial.pinch_pos[:, 0] - opening[0]
        if not trial.success[-1]:
            depth = np.minimum(depth, -0.01)
        return [
            {"pinch_to_opening_m": d, "pinch_depth_m": x, "touching_goalpost": False, "goalpost_touches": 0}
            for d, x in zip(to_opening.tolist(), depth.tolist(), strict=True)
        ]

    return Motion(waypoints, 0.5, Z, 0.5, progress, end_mode="translation")


MOTIONS: dict[str, Callable[[Scene, dict[str, Any]], Motion]] = {
    "banana": _banana,
    "cereal": _cereal,
    "cabinet": _cabinet,
    "practice": _practice,
    "rotation": _rotation,
    "translation": _translation,
}
"""Task scene -> its motion (scenes.registry's tasks)."""
