"""Task scenes of the Point and Go study: the Kinova Gen3 arm in a kitchen.

Imports only MuJoCo and numpy: no web, no controllers.
"""

from scenes.errors import SceneError, TaskOptionError, UnknownSceneError
from scenes.registry import SCENE_NAMES, TASKS, make_scene, make_task
from scenes.scene import Scene
from scenes.task import Task, TaskStatus

__all__ = [
    "SCENE_NAMES",
    "TASKS",
    "Scene",
    "SceneError",
    "Task",
    "TaskOptionError",
    "TaskStatus",
    "UnknownSceneError",
    "make_scene",
    "make_task",
]
