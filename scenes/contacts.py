"""Contact queries on MuJoCo data, by sets of bodies."""

from __future__ import annotations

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


def pressed_hardest(model: mujoco.MjModel, data: mujoco.MjData, mask: np.ndarray) -> int | None:
    """The geom outside the bodies of ``mask`` that an active contact presses hardest
    against a body of ``mask`` (by the contact's normal force), or None if none does."""
    best, best_force = None, 0.0
    force = np.zeros(6)  # in the contact's frame: the normal force first, then friction
    for i in range(data.ncon):
        contact = data.contact[i]
        if contact.exclude != 0:
            continue
        first, second = (int(g) for g in contact.geom)
        inside = mask[model.geom_bodyid[first]], mask[model.geom_bodyid[second]]
        if inside[0] == inside[1]:
            continue
        mujoco.mj_contactForce(model, data, i, force)
        if force[0] > best_force:
            best, best_force = (second if inside[0] else first), float(force[0])
    return best
