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
