"""Props that are easier to build in code than to write out in MJCF."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

BOWL_WALL_SEGMENTS = 16
"""Box segments in a bowl's wall: MuJoCo collides with convex shapes only,
so a concave bowl is a ring of boxes; 16 leave no gap a 14 mm particle can pass."""


@dataclass(frozen=True)
class Bowl:
    """A static bowl standing on a surface. Positions in the base frame, lengths in [m]."""

    name: str
    center_xy: tuple[float, float]
    floor_z: float
    """Height of the surface the bowl stands on."""
    inner_radius: float = 0.09
    wall_height: float = 0.06
    wall_thickness: float = 0.008
    bottom_thickness: float = 0.008

    @property
    def inner_bottom_z(self) -> float:
        return self.floor_z + self.bottom_thickness

    @property
    def rim_z(self) -> float:
        return self.floor_z + self.wall_height

    def contains(self, points: np.ndarray, margin_above_rim: float = 0.03) -> np.ndarray:
        """Which of ``points`` (n, 3), base frame, lie inside the bowl (n,) bool."""
        radial = np.linalg.norm(points[:, :2] - np.asarray(self.center_xy), axis=1)
        z = points[:, 2]
        return (radial < self.inner_radius) & (z > self.floor_z) & (z < self.rim_z + margin_above_rim)

    def add_to(self, spec: mujoco.MjSpec) -> None:
        """Add the bowl to the world as a static body of geoms of class ``furniture``."""
        furniture = spec.find_default("furniture")
        body = spec.worldbody.add_body(name=self.name, pos=[*self.center_xy, self.floor_z])
        body.add_geom(
            name=f"{self.name}_bottom",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[self.inner_radius + self.wall_thickness, self.bottom_thickness / 2, 0],
            pos=[0, 0, self.bottom_thickness / 2],
            material="ceramic",
            default=furniture,
        )
        ring_radius = self.inner_radius + self.wall_thickness / 2
        half_chord = ring_radius * np.tan(np.pi / BOWL_WALL_SEGMENTS) + self.wall_thickness / 2
        for k in range(BOWL_WALL_SEGMENTS):
            angle = 2 * np.pi * k / BOWL_WALL_SEGMENTS
            body.add_geom(
                name=f"{self.name}_wall_{k}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[self.wall_thickness / 2, half_chord, self.wall_height / 2],
                pos=[ring_radius * np.cos(angle), ring_radius * np.sin(angle), self.wall_height / 2],
                quat=[np.cos(angle / 2), 0, 0, np.sin(angle / 2)],
                material="ceramic",
                default=furniture,
            )
