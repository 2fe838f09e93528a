"""MuJoCo bodies as triangle meshes, for a viewer: one mesh per body, in the body's frame.

A body's mesh is made once per process, from what it is made of (its geoms' shapes,
sizes, poses in the body and colours); the fork server makes every scene's before any
session forks from it (server/live/warm_scenes.py), so each session's view finds
its meshes made, and shares their memory with the other sessions.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh

VISIBLE_GROUPS = (0, 1, 2)
"""Geom groups a participant sees: furniture, props, robot (4 holds the debug sites)."""
PLANE_HALF_THICKNESS_M = 0.005
CYLINDER_SECTIONS = 24


@dataclass(frozen=True)
class BodyMesh:
    """The visible geoms of one body, merged, in the body frame; ``key`` is equal for
    bodies that look the same (so a viewer can draw them as one batch)."""

    body: int
    mesh: trimesh.Trimesh
    key: bytes


_MADE: dict[bytes, trimesh.Trimesh] = {}
"""Each body's merged mesh made in this process, by its key (BodyMesh.key: everything
:func:`geom_mesh` makes a geom's mesh from). Never changed once made: a viewer only
reads it."""


def body_meshes(model: mujoco.MjModel) -> list[BodyMesh]:
    """Every body that has something to see, with its merged mesh."""
    geoms: dict[int, list[int]] = {}
    for geom in range(model.ngeom):
        if model.geom_group[geom] not in VISIBLE_GROUPS or _rgba(model, geom)[3] == 0:
            continue
        geoms.setdefault(int(model.geom_bodyid[geom]), []).append(geom)
    merged = []
    for body, its_geoms in geoms.items():
        key = b"".join(_geom_signature(model, geom) for geom in its_geoms)
        mesh = _MADE.get(key)
        if mesh is None:
            combined = trimesh.util.concatenate([geom_mesh(model, geom) for geom in its_geoms])
            if not isinstance(combined, trimesh.Trimesh):
                raise TypeError(f"body {body}'s geoms did not merge into one mesh")
            mesh = _MADE[key] = combined
        merged.append(BodyMesh(body, mesh, key))
    return merged


def geom_mesh(model: mujoco.MjModel, geom: int) -> trimesh.Trimesh:
    """One geom as a coloured mesh in its body's frame."""
    kind, size = model.geom_type[geom], model.geom_size[geom]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        mesh = trimesh.creation.box(extents=2 * size)
    elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        mesh = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[CYLINDER_SECTIONS, 8])
    elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        mesh = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=CYLINDER_SECTIONS)
    elif kind == mujoco.mjtGeom.mjGEOM_PLANE:
        mesh = trimesh.creation.box(extents=[2 * size[0], 2 * size[1], 2 * PLANE_HALF_THICKNESS_M])
        mesh.apply_translation([0.0, 0.0, -PLANE_HALF_THICKNESS_M])
    else:
        raise ValueError(f"geom type {mujoco.mjtGeom(kind).name} has no mesh here")
    transform = np.eye(4)
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, model.geom_quat[geom])
    transform[:3, :3] = rotation.reshape(3, 3)
    transform[:3, 3] = model.geom_pos[geom]
    mesh.apply_transform(transform)
    mesh.visual.face_colors = np.round(255 * _rgba(model, geom)).astype(np.uint8)
    return mesh


def _rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """The geom's colour: its material's, times the mean colour of the material's texture."""
    material = model.geom_matid[geom]
    if material < 0:
        return model.geom_rgba[geom]
    rgba = model.mat_rgba[material].copy()
    texture = model.mat_texid[material, mujoco.mjtTextureRole.mjTEXROLE_RGB]
    if texture >= 0:
        start, channels = model.tex_adr[texture], model.tex_nchannel[texture]
        size = model.tex_width[texture] * model.tex_height[texture] * channels
        pixels = model.tex_data[start : start + size].reshape(-1, channels)
        rgba[:3] *= pixels[:, :3].mean(axis=0) / 255.0
    return rgba


def _geom_signature(model: mujoco.MjModel, geom: int) -> bytes:
    """What :func:`geom_mesh` makes the geom's mesh from: its type, size, pose in its
    body and colour."""
    parts = (model.geom_type[geom : geom + 1], model.geom_size[geom], model.geom_pos[geom])
    return b"".join(
        np.asarray(part).tobytes() for part in (*parts, model.geom_quat[geom], _rgba(model, geom))
    )
