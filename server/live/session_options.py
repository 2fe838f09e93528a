"""A live session's scene options and control settings, checked in the web server
before its process is started: what would be refused there is refused here, with what
would have been valid."""

from __future__ import annotations

import inspect
from dataclasses import fields as dataclass_fields
from typing import Any

from controllers import ControllerError, ControlSettings
from scenes import SceneError
from scenes.registry import TASKS, make_task
from server.live.errors import SessionRefusedError


def control_settings(control: dict[str, float] | None) -> ControlSettings | None:
    """ControlSettings from a dict of its fields (alpha, speed caps: ``alpha_rad``,
    ``linear_speed_m_s``, ``angular_speed_rad_s``, ...); unknown or invalid fields are
    refused (SessionRefusedError) with the valid ones."""
    if control is None:
        return None
    valid = [field.name for field in dataclass_fields(ControlSettings)]
    unknown = sorted(set(control) - set(valid))
    if unknown:
        raise SessionRefusedError(f"unknown control settings {unknown}; valid: {', '.join(valid)}")
    try:
        return ControlSettings(**control)
    except ControllerError as error:
        raise SessionRefusedError(str(error)) from None


def check_scene_options(scene: str, options: dict[str, Any] | None) -> None:
    """Refuse (SessionRefusedError) options the scene's task does not take or whose
    values it refuses, naming the options it takes (a task is made without its
    scene: a fraction of a millisecond)."""
    task = TASKS.get(scene)
    if task is None or not options:
        return  # an unknown scene is refused by the session, with the valid scenes
    taken = [
        parameter.name
        for parameter in list(inspect.signature(task).parameters.values())
        if parameter.kind in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY)
    ]
    valid = ", ".join(taken) or "none"
    unknown = sorted(set(options) - set(taken))
    if unknown:
        raise SessionRefusedError(f"unknown options {unknown} for scene {scene!r}; valid: {valid}")
    try:
        make_task(scene, **options)
    except SceneError as error:
        raise SessionRefusedError(str(error)) from None
    except (TypeError, ValueError) as error:
        raise SessionRefusedError(
            f"options {options} for scene {scene!r} are not valid ({error}); options: {valid}"
        ) from None
