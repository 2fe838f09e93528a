"""The rotation experiment: point a hand-held laser at a named target (paper, Experiments)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from scenes.errors import TaskOptionError
from scenes.robot import FINGER_TRAVEL_M, RobotIndex
from scenes.task import ROTATION_STUDY_NOISE, Task, TaskStatus

BOARD_FACE_X = 0.99
"""The board's front face (rotation.xml: board centre x 1.0, half-thickness 0.01)."""
TARGET_RADIUS_M = 0.03
TARGET_THICKNESS_M = 0.001
"""The circles are discs standing this far out of the board's face."""
DWELL_S = 1.0
"""The dot must stay inside the target this long, continuously (the paper's
"static position over the target")."""
LASER_RADIUS_M = 0.011
LASER_EMITTER_Z = 0.171
"""Emitter position along the gripper's z axis, just beyond the fingertips [m]."""


@dataclass(frozen=True)
class Target:
    """A coloured circle on the board; centre (y, z) in the base frame [m].

    ``name`` is its colour, the option value a trial records; ``place`` is where it
    is on the board as the participant sees it (from behind the arm, +y on the
    left), the name a participant who cannot tell the colours apart is given."""

    name: str
    place: str
    y: float
    z: float
    rgba: tuple[float, float, float, float]


TARGETS = {
    t.name: t
    for t in (
        Target("red", "top left", 0.13, 0.53, (0.85, 0.1, 0.1, 1)),
        Target("green", "top right", -0.13, 0.53, (0.1, 0.65, 0.2, 1)),
        Target("blue", "bottom left", 0.13, 0.34, (0.1, 0.3, 0.85, 1)),
        Target("yellow", "bottom right", -0.13, 0.34, (0.95, 0.8, 0.1, 1)),
        Target("purple", "top middle", 0.0, 0.60, (0.55, 0.2, 0.7, 1)),
    )
}
"""Two columns of two (left and right, top and bottom) and one above them in the
middle. Seen from the laser's start position (0.63, 0, 0.43), 0.36 m from the
board, each target is 15-25 degrees off the start pointing direction: inside
the 45-degree reach of one position-controlled rotation."""


class RotationTask(Task):
    name = "rotation"
    instruction = "Point the laser at the named target and hold it there for one second."
    xml_file = "rotation.xml"
    start_noise = ROTATION_STUDY_NOISE
    gripper_start = 1.0 - LASER_RADIUS_M / FINGER_TRAVEL_M
    """Fingers closed on the laser pointer."""

    def __init__(self, target: str | None = None) -> None:
        if target is not None and target not in TARGETS:
            raise TaskOptionError(f"unknown target {target!r}; valid targets: {', '.join(TARGETS)}")
        self._fixed_target = target
        self.target = TARGETS[target or "red"]
        self._inside_since: float | None = None
        self._done = False

    def build(self, spec: mujoco.MjSpec) -> None:
        gripper = spec.body("gripper_base")
        gripper.add_geom(
            name="laser_pointer",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            fromto=[0, 0, 0.06, 0, 0, LASER_EMITTER_Z - 0.001],
            size=[LASER_RADIUS_M, 0, 0],
            mass=0.05,
            rgba=[0.2, 0.2, 0.22, 1],
            default=spec.find_default("gen3"),
        )
        gripper.add_site(name="laser_emitter", pos=[0, 0, LASER_EMITTER_Z], size=[0.004, 0, 0])
        board = spec.body("board")
        for target in TARGETS.values():
            board.add_geom(
                name=f"target_{target.name}",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                pos=[BOARD_FACE_X - TARGET_THICKNESS_M / 2, target.y, target.z],
                quat=[np.sqrt(0.5), 0, np.sqrt(0.5), 0],
                size=[TARGET_RADIUS_M, TARGET_THICKNESS_M / 2, 0],
                rgba=list(target.rgba),
                default=spec.find_default("decor"),
            )

    def bind(self, model: mujoco.MjModel, robot: RobotIndex) -> None:
        super().bind(model, robot)
        self._emitter = model.site("laser_emitter").id
        self._dot_body = model.body("laser_dot").id
        self._dot_mocap = int(model.body_mocapid[self._dot_body])
        self._board = model.body("board").id
        self._geom_hit = np.zeros(1, dtype=np.int32)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        if self._fixed_target is None:
            self.target = TARGETS[str(rng.choice(list(TARGETS)))]
        self._inside_since = None
        self._done = False

    def laser_dot(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray | None:
        """Where the beam first hits the board (3,) base frame, or None if it misses it."""
        origin = data.site_xpos[self._emitter]
        direction = data.site_xmat[self._emitter].reshape(3, 3)[:, 2]
        distance = mujoco.mj_ray(model, data, origin, direction, None, 1, self._dot_body, self._geom_hit)
        if distance < 0 or model.geom_bodyid[self._geom_hit[0]] != self._board:
            return None
        return origin + distance * direction

    def observe(self, model: mujoco.MjModel, data: mujoco.MjData) -> TaskStatus:
        """Done (and it stays done) once the dot has dwelt in the target for DWELL_S."""
        dot = self.laser_dot(model, data)
        if dot is None:
            self._inside_since = None
            return TaskStatus(success=self._done, progress={"dot_on_board": False, "dwell_s": 0.0})
        data.mocap_pos[self._dot_mocap] = dot
        distance = float(np.hypot(dot[1] - self.target.y, dot[2] - self.target.z))
        if distance <= TARGET_RADIUS_M:
            if self._inside_since is None:
                self._inside_since = float(data.time)
        else:
            self._inside_since = None
        dwell = 0.0 if self._inside_since is None else float(data.time) - self._inside_since
        self._done = self._done or dwell >= DWELL_S
        return TaskStatus(
            success=self._done,
            progress={"dot_on_board": True, "dot_to_target_m": distance, "dwell_s": dwell},
        )

    def trial_instruction(self) -> str:
        target = self.target
        return (
            f"Point the laser at the {target.place} circle (the {target.name} one)"
            " and hold it there for one second."
        )

    def options(self) -> dict[str, str]:
        return {"target": self.target.name}
