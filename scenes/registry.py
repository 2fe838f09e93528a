"""Scene names to tasks: the one place that lists the project's task scenes."""

from __future__ import annotations

from typing import Any

from scenes.errors import UnknownSceneError
from scenes.scene import Scene
from scenes.task import Task
from scenes.tasks.banana import BananaTask
from scenes.tasks.cabinet import CabinetTask
from scenes.tasks.cereal import CerealTask
from scenes.tasks.practice import PracticeTask
from scenes.tasks.rotation import RotationTask
from scenes.tasks.translation import TranslationTask

TASKS: dict[str, type[Task]] = {
    task.name: task
    for task in (BananaTask, CerealTask, CabinetTask, RotationTask, TranslationTask, PracticeTask)
}
"""The user study's three tasks, the two ablation experiments, then the tutorials' free practice."""

SCENE_NAMES: tuple[str, ...] = tuple(TASKS)


def make_task(name: str, **options: Any) -> Task:
    """A fresh task by scene name; ``options`` go to its constructor."""
    try:
        task_type = TASKS[name]
    except KeyError:
        raise UnknownSceneError(name, list(SCENE_NAMES)) from None
    return task_type(**options)


def make_scene(name: str, **options: Any) -> Scene:
    """A compiled scene by name, reset to its start with seed 0."""
    return Scene(make_task(name, **options))
