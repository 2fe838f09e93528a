"""Randomised placement of the props a task depends on, on top of the scene's reset.

The scenes are the study's, unchanged: their reset puts every prop where the
participants find it. A demonstration then shifts the props its task depends
on by a small random amount drawn from the trial's seed, within what the
task can still be done from (the ranges below, each with its reason), and
lets the physics settle. Static geometry (plates, bowls, cabinets) stays put.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from scenes import Scene
from scenes.tasks.cabinet import CabinetTask
from scenes.tasks.cereal import PARTICLE_COUNT

PLACEMENT_STREAM = 1
"""The placement's random stream is (seed, 1): drawn from the trial's seed, but apart
from the stream :meth:`scenes.Scene.reset` draws the start noise from."""
SETTLE_S = 0.1
"""Physics run after the props are moved, the arm held still (then the clock restarts at 0)."""

BANANA_SHIFT_X_M = 0.02
"""The banana, apple and orange move together by up to +-2 cm along the banana (x):
the banana (20 cm long) stays on the plate (24 cm across)."""
BANANA_SHIFT_Y_M = 0.015
"""... and up to +-1.5 cm across it: the fruit stay on the plate, the gaps the same."""
BANANA_YAW_RAD = np.deg2rad(8.0)
"""The banana turns by up to +-8 degrees about the vertical: its gaps to the apple and
the orange stay above 13 mm (14 mm unturned; measured over seeds 0-59), so they
still block a grasp of its middle and none is pushed."""
CEREAL_SHIFT_X_M = 0.02
"""The cereal box (with its cereal) moves up to +-2 cm in depth: its front stays
inside the overhead cabinet's open front (x = 0.62 m), its back 15 cm clear of
the cabinet's back wall."""
CEREAL_SHIFT_Y_M = 0.04
"""... and up to +-4 cm sideways: 13 cm or more from either side wall."""
DOOR_CRACKED_DEG = 5.0
"""The cabinet door starts at the scene's start (closed) or up to 5 degrees further
open: a door not quite shut, whose gap at the handle's edge (31 mm, 36 cm x sin 5)
is still too narrow for the open fingers (85 mm), so the way in is the handle still."""


def place_banana(scene: Scene, rng: np.random.Generator) -> None:
    shift = np.array(
        [
            rng.uniform(-BANANA_SHIFT_X_M, BANANA_SHIFT_X_M),
            rng.uniform(-BANANA_SHIFT_Y_M, BANANA_SHIFT_Y_M),
            0.0,
        ]
    )
    yaw = rng.uniform(-BANANA_YAW_RAD, BANANA_YAW_RAD)
    for body in ("banana", "apple", "orange"):
        _shift_free_body(scene, body, shift)
    _turn_free_body(scene, "banana", yaw)


def place_cereal(scene: Scene, rng: np.random.Generator) -> None:
    shift = np.array(
        [
            rng.uniform(-CEREAL_SHIFT_X_M, CEREAL_SHIFT_X_M),
            rng.uniform(-CEREAL_SHIFT_Y_M, CEREAL_SHIFT_Y_M),
            0.0,
        ]
    )
    _shift_free_body(scene, "cereal_box", shift)
    model, data = scene.model, scene.data
    for i in range(PARTICLE_COUNT):  # the cereal goes with its box: three slide joints each
        for axis, offset in zip("xy", shift[:2], strict=True):
            data.qpos[model.joint(f"cereal_{i}_{axis}").qposadr[0]] += offset


def place_cabinet(scene: Scene, rng: np.random.Generator) -> None:
    task = scene.task
    assert isinstance(task, CabinetTask)  # PLACEMENTS is keyed by the scene's name
    angle_deg = task.start_angle_deg + rng.uniform(0.0, DOOR_CRACKED_DEG)
    scene.data.qpos[scene.model.joint("door_hinge").qposadr[0]] = np.deg2rad(angle_deg)


PLACEMENTS: dict[str, Callable[[Scene, np.random.Generator], None]] = {
    "banana": place_banana,
    "cereal": place_cereal,
    "cabinet": place_cabinet,
}


def randomise_placement(scene: Scene, seed: int) -> None:
    """Move the scene's task props by the seed's draw and let them settle (after reset)."""
    PLACEMENTS[scene.name](scene, np.random.default_rng((seed, PLACEMENT_STREAM)))
    mujoco.mj_forward(scene.model, scene.data)
    scene.step(round(SETTLE_S / scene.dt))
    scene.data.time = 0.0


def _shift_free_body(scene: Scene, body: str, shift: np.ndarray) -> None:
    address = int(scene.model.joint(scene.model.body(body).jntadr[0]).qposadr[0])
    scene.data.qpos[address : address + 3] += shift


def _turn_free_body(scene: Scene, body: str, yaw_rad: float) -> None:
    """Turn a free body about the vertical through its origin by ``yaw_rad``."""
    address = int(scene.model.joint(scene.model.body(body).jntadr[0]).qposadr[0]) + 3
    turn = np.array([np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2)])  # wxyz
    quat = np.empty(4)
    mujoco.mju_mulQuat(quat, turn, scene.data.qpos[address : address + 4].copy())
    scene.data.qpos[address : address + 4] = quat
