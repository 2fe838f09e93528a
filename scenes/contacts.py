"""Contact queries on MuJoCo data, by sets of bodies."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np


def body_mask(model: mujoco.MjModel, bodies: object) -> np.ndarray:
    """A boolean mask over the model's bodies, shape (nbody,), true for ``bodies``."""
    mask = np.zeros(model.nbody, dtype=bool)
    mask[np.fromiter(bodies, dtype=int)] = True  # type: ignore[call-overload]
    return mask


def touching(model: mujoco.MjModel, data: mujoco.MjData, first: np.ndarray, second: np.ndarray) -> bool:
    """Whether an active contact joins a body of mask ``first`` to a body of mask ``second``."""
    if data.ncon == 0:
        return False
    contacts = data.contact
    active = contacts.exclude == 0
    bodies = model.geom_bodyid[contacts.geom[active]]  # (n, 2)
    a, b = bodies[:, 0], bodies[:, 1]
    return bool(np.any((first[a] & second[b]) | (first[b] & second[a])))


@dataclass
class _Pressing:
    """What one thing outside a mask takes from the mask's bodies: its summed normal
    force [N], one of its geoms, and the mask's bodies that touch it."""

    force: float
    geom: int
    by: set[int] = field(default_factory=set)


def pressed_hardest(
    model: mujoco.MjModel, data: mujoco.MjData, mask: np.ndarray, fingers: frozenset[int]
) -> int | None:
    """A geom of the thing outside the bodies of ``mask`` that they press hardest on (the
    normal forces of its active contacts summed: per body, each geom of the world on its
    own), or None if they press on nothing. A body held between both ``fingers`` (two
    body ids of ``mask``) is passed over while they press on anything else; pressed on
    nothing else, what the held body presses on is named (the plate a held banana is
    pushed onto), else the held body itself."""
    pressed = _pressed(model, data, mask)
    held = [key for key, pressing in pressed.items() if key > 0 and fingers <= pressing.by]
    others = {key: pressing for key, pressing in pressed.items() if key not in held}
    if not others and held:
        grown = mask.copy()
        grown[held] = True
        others = _pressed(model, data, grown) or pressed
    best = max(others.values(), key=lambda pressing: pressing.force, default=None)
    return best.geom if best is not None and best.force > 0.0 else None


def _pressed(model: mujoco.MjModel, data: mujoco.MjData, mask: np.ndarray) -> dict[int, _Pressing]:
    """Each thing outside ``mask`` in active contact with a body of it, by its body's id
    (a geom of the world: minus one minus the geom's id)."""
    if data.ncon == 0:
        return {}
    contacts = data.contact
    bodies = model.geom_bodyid[contacts.geom]  # (n, 2)
    inside = mask[bodies]
    across = np.flatnonzero((contacts.exclude == 0) & (inside[:, 0] != inside[:, 1]))
    pressed: dict[int, _Pressing] = {}
    force = np.zeros(6)  # in the contact's frame: the normal force first, then friction
    for i in across:
        side = 1 if inside[i, 0] else 0  # the geom outside the mask
        geom, toucher = int(contacts.geom[i, side]), int(bodies[i, 1 - side])
        body = int(bodies[i, side])
        key = body if body != 0 else -1 - geom
        mujoco.mj_contactForce(model, data, int(i), force)
        pressing = pressed.setdefault(key, _Pressing(0.0, geom))
        pressing.force += float(force[0])
        pressing.by.add(toucher)
    return pressed
