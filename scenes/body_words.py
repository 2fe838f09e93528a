"""The scenes' things in words, for the participant ("held back: pressing on the apple")."""

from __future__ import annotations

import mujoco

WORDS = {
    "target_bowl": "the bowl",
    "overhead_cabinet": "the cabinet",
    "door": "the cabinet's door",
    "cereal_box": "the cereal box",
    "block_red": "the red block",
    "block_blue": "the blue block",
}
"""Bodies (and the world's geoms) whose name does not say itself with "the" before it
and its underscores as spaces (scenes/assets/*.xml, scenes/tasks/*.py)."""


def geom_words(model: mujoco.MjModel, geom: int) -> str:
    """What the participant would call ``geom``: its body ("the table", for a table
    leg), or itself if it is fixed to the world ("the floor", "the wall")."""
    body = int(model.geom_bodyid[geom])
    name = model.geom(geom).name if body == 0 else model.body(body).name
    if name.startswith("cereal_") and name.removeprefix("cereal_").isdigit():
        return "the cereal"  # one of the box's particles
    return WORDS.get(name, "the " + name.replace("_", " ") if name else "something")
