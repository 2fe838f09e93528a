"""Whether this installation can run a preset, checked before a study is made of it.

``study`` may not import :mod:`controllers`, so a preset checks its system names only
against the names it is given (:meth:`Preset.usable`). What else a trial needs from
the controllers is checked here: every system of the preset in every scene its plan
runs it in (each task's scene, and the tutorial's practice scene when the preset has
a tutorial), so that weights SCL lacks are found when a study is created, not by a
participant halfway through it.
"""

from __future__ import annotations

import controllers
from controllers.errors import ControllerError
from study.errors import PresetError
from study.protocol.flow import PRACTICE_SCENE
from study.protocol.presets import Preset


def plan_scenes(preset: Preset) -> tuple[str, ...]:
    """Every scene a participant's plan of ``preset`` runs trials in, each once."""
    scenes = preset.task_names
    return (*scenes, PRACTICE_SCENE) if preset.tutorial and PRACTICE_SCENE not in scenes else scenes


def runnable(preset: Preset) -> Preset:
    """``preset``, if every system it names exists and can run in every scene of its
    plan (``controllers.system_identity``: SCL loads its weights); else a PresetError
    that names each system and scene that cannot, and why."""
    preset.usable(controllers.SYSTEM_NAMES)
    failures: dict[str, list[str]] = {}
    for system in preset.system_names:
        for scene in plan_scenes(preset):
            try:
                controllers.system_identity(system, scene)
            except ControllerError as error:
                failures.setdefault(str(error), []).append(f"{system} in {scene}")
    if failures:
        reasons = "; ".join(f"{', '.join(where)}: {reason}" for reason, where in failures.items())
        raise PresetError(f"preset {preset.name!r} cannot run here: {reasons}")
    return preset
