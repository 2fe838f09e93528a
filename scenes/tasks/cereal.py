"""Cereal pick and pour (paper, User Study: Tasks)."""

from __future__ import annotations

import itertools

import mujoco
import numpy as np

from scenes.errors import SceneError, TaskOptionError
from scenes.kitchen import TABLE_TOP_Z
from scenes.props import Bowl
from scenes.robot import RobotIndex
from scenes.task import Task, TaskStatus

SHELF_TOP_Z = 0.42
"""Top of the overhead cabinet's floor (cereal.xml)."""

BOX_CENTER = (0.72, -0.25, SHELF_TOP_Z + 0.11)
BOX_HALF_SIZE = (0.07, 0.03, 0.11)
"""Outer half-sizes [m]: 14 cm deep (x), 6 cm wide (y, what the fingers span), 22 cm tall."""
BOX_WALL_M = 0.005
BOX_MASS_KG = 0.15
"""An opened cereal box without its contents."""

PARTICLE_COUNT = 40
PARTICLE_RADIUS_M = 0.007
PARTICLE_MASS_KG = 0.002
PARTICLE_AXES = ("x", "y", "z")
"""Particles translate but do not turn: three slide joints instead of a free
joint. Grains slide rather than roll, and the scene has 135 degrees of freedom
instead of 255: measured on the 2-core development machine, 95 instead of
281 microseconds per step."""
PARTICLE_SPACING_M = 0.02
"""Start lattice spacing inside the box; the particles settle during reset."""


class CerealTask(Task):
    name = "cereal"
    instruction = "Take the cereal box from the cabinet and pour the cereal into the bowl."
    xml_file = "cereal.xml"

    bowl = Bowl("target_bowl", center_xy=(0.55, 0.1), floor_z=TABLE_TOP_Z)

    def __init__(self, success_fraction: float = 0.5) -> None:
        if not 0.0 < success_fraction <= 1.0:
            raise TaskOptionError(f"success_fraction must be in (0, 1], got {success_fraction}")
        self.success_fraction = success_fraction
        """Fraction of the particles that must be in the bowl for success (a setting)."""

    def build(self, spec: mujoco.MjSpec) -> None:
        self.bowl.add_to(spec)
        _add_cereal_box(spec)
        prop = spec.find_default("prop")
        for i, pos in enumerate(particle_start_positions()):
            body = spec.worldbody.add_body(name=f"cereal_{i}", pos=pos)
            for axis_name, axis in zip(PARTICLE_AXES, np.eye(3), strict=True):
                body.add_joint(name=f"cereal_{i}_{axis_name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
            body.add_geom(
                name=f"cereal_{i}",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[PARTICLE_RADIUS_M, 0, 0],
                mass=PARTICLE_MASS_KG,
                friction=[0.4, 0.005, 0.0001],
                rgba=[0.85, 0.62, 0.25, 1],
                default=prop,
            )

    def bind(self, model: mujoco.MjModel, robot: RobotIndex) -> None:
        super().bind(model, robot)
        self._particles = np.array([model.body(f"cereal_{i}").id for i in range(PARTICLE_COUNT)])
        self._box = model.body("cereal_box").id

    def observe(self, model: mujoco.MjModel, data: mujoco.MjData) -> TaskStatus:
        positions = data.xpos[self._particles]  # (n, 3)
        in_bowl = int(np.count_nonzero(self.bowl.contains(positions)))
        box_points = positions - data.xpos[self._box]
        box_frame = data.xmat[self._box].reshape(3, 3)
        in_box = np.all(np.abs(box_points @ box_frame) < np.asarray(BOX_HALF_SIZE), axis=1)
        spilled = PARTICLE_COUNT - in_bowl - int(np.count_nonzero(in_box))
        fraction = in_bowl / PARTICLE_COUNT
        return TaskStatus(
            success=fraction >= self.success_fraction,
            progress={
                "particles_in_bowl": in_bowl,
                "particles_in_box": int(np.count_nonzero(in_box)),
                "particles_spilled": spilled,
                "fraction_in_bowl": fraction,
                "box_height_m": float(data.xpos[self._box][2] - TABLE_TOP_Z),
            },
        )

    def options(self) -> dict[str, str]:
        return {"success_fraction": str(self.success_fraction)}


def particle_start_positions() -> list[list[float]]:
    """Lattice points inside the box (base frame), bottom layer first."""
    inner = np.asarray(BOX_HALF_SIZE) - BOX_WALL_M - PARTICLE_RADIUS_M
    axes = [np.arange(-inner[k], inner[k] + 1e-9, PARTICLE_SPACING_M) for k in range(2)]
    layers = np.arange(-inner[2], inner[2], PARTICLE_SPACING_M * 0.9)
    points = [
        [BOX_CENTER[0] + x, BOX_CENTER[1] + y, BOX_CENTER[2] + z]
        for z, x, y in itertools.product(layers, axes[0], axes[1])
    ]
    if len(points) < PARTICLE_COUNT:
        raise SceneError(f"the cereal box holds {len(points)} particles, not {PARTICLE_COUNT}")
    return points[:PARTICLE_COUNT]


def _add_cereal_box(spec: mujoco.MjSpec) -> None:
    """A thin-walled box open at the top, as a free body of five wall geoms."""
    hx, hy, hz = BOX_HALF_SIZE
    t = BOX_WALL_M / 2
    walls = {
        "bottom": ([0, 0, -hz + t], [hx, hy, t]),
        "front": ([-hx + t, 0, 0], [t, hy, hz]),
        "back": ([hx - t, 0, 0], [t, hy, hz]),
        "left": ([0, hy - t, 0], [hx - 2 * t, t, hz]),
        "right": ([0, -hy + t, 0], [hx - 2 * t, t, hz]),
    }
    volumes = {name: float(np.prod(size)) for name, (_, size) in walls.items()}
    prop = spec.find_default("prop")
    body = spec.worldbody.add_body(name="cereal_box", pos=list(BOX_CENTER))
    body.add_freejoint(name="cereal_box")
    for name, (pos, size) in walls.items():
        body.add_geom(
            name=f"cereal_box_{name}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=pos,
            size=size,
            mass=BOX_MASS_KG * volumes[name] / sum(volumes.values()),
            rgba=[0.85, 0.18, 0.14, 1] if name in ("left", "right") else [0.95, 0.8, 0.2, 1],
            default=prop,
        )
