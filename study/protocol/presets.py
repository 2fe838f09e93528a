"""Protocol presets: a study's systems, tasks, trials and questionnaires, as data.

The built-in presets are the TOML files in ``study/protocol/presets/`` (one per experiment of
the paper); a lab edits them, or writes its own file, and bumps its ``version``.
A study stores the whole preset as it was loaded (:meth:`Preset.protocol`), so a
later edit of the file does not change a running study.

This package may not import :mod:`controllers` (pinocchio) or :mod:`scenes`
(mujoco): system and scene names are checked by the caller
(:meth:`Preset.usable` takes ``controllers.SYSTEM_NAMES``), scene options by the
scene when a trial starts.
"""

from __future__ import annotations

import tomllib
from collections.abc import Collection, Mapping
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from study.errors import PresetError, UnknownPresetError

CONTROL_MODES: tuple[str, ...] = ("translation", "rotation")
"""The modes of the mode-switching systems (``controllers.MODES``; a test checks they agree)."""
ONE_MODE_SYSTEMS: dict[str, str] = {"scl": "scl"}
"""Systems without mode switching, and the name of their one mode
(``controllers.system_modes``; a test checks they agree)."""
MODE_NAMES: tuple[str, ...] = (*CONTROL_MODES, *ONE_MODE_SYSTEMS.values())
"""Every mode a system may be in (what a tick log's ``mode`` holds)."""

MAX_SYSTEMS = 26
"""Participants see systems as "System A" … "System Z"."""

MAX_ANGULAR_SPEED_RAD_S = 1.22
"""No tool turn faster than the Gen3's wrist joints turn (shared/reference/kinova-gen3.md)."""
MAX_LINEAR_SPEED_M_S = 0.5
"""No pinch moves faster than the Gen3 moves its tool (Kinova Gen3 datasheet: maximum
Cartesian translation speed 50 cm/s)."""
MAX_TRIAL_TIME_LIMIT_S = 3600.0
"""An hour: far past any preset's limit (the paper states none), short of a trial nobody
can sit through."""
DEFAULT_TRIAL_TIME_LIMIT_S = 300.0
"""Five minutes: this project's choice, not the paper's (it states no limit); each preset
sets its own (study/protocol/presets/*.toml say why, docs/study.md)."""

TutorialWhen = Literal["first-time", "every-task", "none"]
"""When a system's tutorial comes: "first-time", before the first block of each system
(one tutorial per system in the study); "every-task", before each task's first block of
each system (with tasks outer and systems inner, every block has one); "none", never."""

PRESET_DIR = resources.files("study.protocol") / "presets"

Name = Annotated[str, Field(pattern=r"^[a-z0-9]+(-[a-z0-9]+)*$", max_length=64)]
Text = Annotated[str, Field(max_length=4000)]
OptionValue = str | int | float | bool


def _invalid(text: str) -> PydanticCustomError:
    """A validation error whose message is ``text`` as written."""
    return PydanticCustomError("preset", "{text}", {"text": text})


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)


class SystemSpec(_Frozen):
    """A control system of the study and the modes a participant may use in it
    (the first is the mode a trial starts in). Left out, they are all the system's
    modes: translation and rotation, or the one mode of a system without mode
    switching (:data:`ONE_MODE_SYSTEMS`), which is all it may be given."""

    name: Name
    modes: list[str] = Field(default_factory=lambda: list(CONTROL_MODES))

    @model_validator(mode="before")
    @classmethod
    def _one_mode_by_default(cls, data: Any) -> Any:
        if isinstance(data, dict) and "modes" not in data and data.get("name") in ONE_MODE_SYSTEMS:
            return {**data, "modes": [ONE_MODE_SYSTEMS[data["name"]]]}
        return data

    @field_validator("modes")
    @classmethod
    def _known_distinct_modes(cls, modes: list[str], info: ValidationInfo) -> list[str]:
        name = info.data.get("name")
        if name in ONE_MODE_SYSTEMS:
            own = ONE_MODE_SYSTEMS[name]
            if modes != [own]:
                raise _invalid(
                    f"{name} has no mode switching: its one mode is {own!r}; leave modes out or give"
                    f" [{own!r}]; got {modes}"
                )
            return modes
        unknown = [mode for mode in modes if mode not in CONTROL_MODES]
        if not modes or unknown or len(set(modes)) != len(modes):
            raise _invalid(f"must be distinct names from {list(CONTROL_MODES)}, at least one; got {modes}")
        return modes


class TaskSpec(_Frozen):
    """A task scene; ``trial_options`` holds the scene options of each recorded
    trial in order (empty: the scene picks from the trial's seed)."""

    scene: Name
    trial_options: list[dict[str, OptionValue]] = Field(default_factory=list)


class StudySettings(_Frozen):
    """The numbers every trial of the study runs with; units in the names."""

    alpha_deg: float = Field(default=45.0, gt=0.0, le=90.0, allow_inf_nan=False)
    """Point and Go's position-controlled rotation reach (paper: 45 degrees)."""
    linear_speed_m_s: float = Field(default=0.10, gt=0.0, le=MAX_LINEAR_SPEED_M_S, allow_inf_nan=False)
    """Pinch speed cap of every system (controllers.ControlSettings default)."""
    angular_speed_rad_s: float = Field(default=0.6, gt=0.0, le=MAX_ANGULAR_SPEED_RAD_S, allow_inf_nan=False)
    """Tool angular speed cap of every system (controllers.ControlSettings default)."""
    trial_time_limit_s: float = Field(
        default=DEFAULT_TRIAL_TIME_LIMIT_S, gt=0.0, le=MAX_TRIAL_TIME_LIMIT_S, allow_inf_nan=False
    )
    """A trial ends as a timeout after this much simulated time: this project's choice, per
    preset (the paper states no limit)."""
    pause_threshold_s: float = Field(default=0.1, gt=0.0, allow_inf_nan=False)
    """Shortest stick-at-neutral time counted as a pause (reference: 100 ms); shorter
    than the trial time limit, or no trial could hold a pause."""
    start_noise: bool = True
    """Trials start from the scene's noisy start pose (paper: noise on the last joints)."""

    @model_validator(mode="after")
    def _pause_within_a_trial(self) -> StudySettings:
        if self.pause_threshold_s >= self.trial_time_limit_s:
            text = (
                f"pause_threshold_s must be shorter than trial_time_limit_s ({self.trial_time_limit_s:g} s);"
                f" got {self.pause_threshold_s:g} s"
            )
            raise PydanticCustomError("preset", "{text}", {"text": text, "field": "pause_threshold_s"})
        return self


class Preset(_Frozen):
    """A study protocol: blocks of trials per task and system, questionnaires, an ending."""

    name: Name
    version: Annotated[str, Field(min_length=1, max_length=32)]
    title: Annotated[str, Field(min_length=1, max_length=200)]
    description: Text = ""
    notes: Text = ""
    systems: list[SystemSpec]
    tasks: list[TaskSpec]
    task_order: Literal["paper", "shuffled"] = "paper"
    """"paper": every participant meets the tasks in the order listed;
    "shuffled": each participant in an order drawn from the study's seed."""
    tutorial: TutorialWhen = "first-time"
    """When each system's tutorial (with free practice) comes (:data:`TutorialWhen`). A
    study made before these three existed stored ``true`` (read as "first-time", what it
    meant) or ``false`` ("none"), and so may a lab's own file."""
    practice_trials: int = Field(default=1, ge=0, le=20)
    recorded_trials: int = Field(ge=1, le=50)
    questionnaires_per_block: list[Literal["tlx", "likert"]] = Field(default_factory=list)
    final: Literal["ranking", "preference"] | None = None
    settings: StudySettings = StudySettings()

    @field_validator("tutorial", mode="before")
    @classmethod
    def _tutorial_as_stored_before(cls, value: Any) -> Any:
        if isinstance(value, bool):
            return "first-time" if value else "none"
        return value

    @field_validator("systems")
    @classmethod
    def _distinct_systems(cls, systems: list[SystemSpec]) -> list[SystemSpec]:
        names = [system.name for system in systems]
        if not systems or len(set(names)) != len(names) or len(names) > MAX_SYSTEMS:
            raise _invalid(f"must list 1 to {MAX_SYSTEMS} distinct systems; got {names}")
        return systems

    @field_validator("tasks")
    @classmethod
    def _distinct_tasks(cls, tasks: list[TaskSpec]) -> list[TaskSpec]:
        scenes = [task.scene for task in tasks]
        if not tasks or len(set(scenes)) != len(scenes):
            raise _invalid(f"must list at least one task, each scene once; got {scenes}")
        return tasks

    @field_validator("questionnaires_per_block")
    @classmethod
    def _distinct_questionnaires(cls, names: list[str]) -> list[str]:
        if len(set(names)) != len(names):
            raise _invalid(f"lists a questionnaire twice: {names}")
        return names

    @model_validator(mode="after")
    def _consistent(self) -> Preset:
        for task in self.tasks:
            if task.trial_options and len(task.trial_options) != self.recorded_trials:
                raise _invalid(
                    f"tasks: {task.scene!r} has {len(task.trial_options)} trial_options but "
                    f"recorded_trials is {self.recorded_trials}; give one per recorded trial, or none"
                )
        if self.final is not None and len(self.systems) < 2:
            raise _invalid(
                f"final: a {self.final} needs at least two systems; this preset has {len(self.systems)}"
            )
        return self

    @property
    def system_names(self) -> tuple[str, ...]:
        return tuple(system.name for system in self.systems)

    @property
    def task_names(self) -> tuple[str, ...]:
        return tuple(task.scene for task in self.tasks)

    def system(self, name: str) -> SystemSpec:
        for system in self.systems:
            if system.name == name:
                return system
        raise PresetError(f"preset {self.name!r} has no system {name!r}; its systems: {self.system_names}")

    def task(self, scene: str) -> TaskSpec:
        for task in self.tasks:
            if task.scene == scene:
                return task
        raise PresetError(f"preset {self.name!r} has no task {scene!r}; its tasks: {self.task_names}")

    def usable(self, known_systems: Collection[str]) -> Preset:
        """This preset, if every system it names is in ``known_systems`` (pass
        ``controllers.SYSTEM_NAMES``); PresetError names the others and the valid ones."""
        known = set(known_systems)
        unknown = [name for name in self.system_names if name not in known]
        if unknown:
            raise PresetError(
                f"preset {self.name!r}: unknown system {', '.join(map(repr, unknown))}; valid systems: "
                f"{', '.join(sorted(known))}"
            )
        return self

    def protocol(self) -> dict[str, Any]:
        """The whole preset as JSON-ready data (what a study stores)."""
        return self.model_dump(mode="json")

    @classmethod
    def from_protocol(cls, protocol: Mapping[str, Any]) -> Preset:
        """The preset a study stored with :meth:`protocol`."""
        return _validated(dict(protocol), f"the stored protocol of preset {protocol.get('name')!r}")


def _where(location: tuple[int | str, ...]) -> str:
    """A pydantic error location as a lab reads its TOML: entries counted from 1."""
    text = ""
    for part in location:
        text += f"[{part + 1}]" if isinstance(part, int) else f".{part}" if text else part
    return text


def _validated(data: dict[str, Any], source: str) -> Preset:
    try:
        return Preset.model_validate(data)
    except ValidationError as error:
        problems = [
            f"{_where(problem['loc'])}: {problem['msg']}" if problem["loc"] else problem["msg"]
            for problem in error.errors()
        ]
        counted = any(isinstance(part, int) for problem in error.errors() for part in problem["loc"])
        raise PresetError(
            f"{source}: {'; '.join(problems)}{' (entries counted from 1)' if counted else ''}"
        ) from None


def load_preset_file(path: Path) -> Preset:
    """A preset from a TOML file; its name is the file's stem."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as error:
        raise PresetError(f"{path}: cannot read the preset ({error})") from None
    except tomllib.TOMLDecodeError as error:
        raise PresetError(f"{path}: not valid TOML ({error})") from None
    if data.setdefault("name", path.stem) != path.stem:
        raise PresetError(
            f"{path}: name: {data['name']!r} differs from the file's name; valid: {path.stem!r}"
        )
    return _validated(data, str(path))


PRESET_NAMES: tuple[str, ...] = tuple(
    sorted(entry.name.removesuffix(".toml") for entry in PRESET_DIR.iterdir() if entry.name.endswith(".toml"))
)
"""The built-in presets, by name."""
MAIN_PRESET = "paper-user-study"
"""The paper's main experiment (its Table II and its abstract's figures): what a new
study starts from unless the experimenter chooses another preset (the others are its
ablations, the rotation and translation studies of Table I)."""


def load_preset(name: str) -> Preset:
    """A built-in preset by name (one of :data:`PRESET_NAMES`)."""
    if name not in PRESET_NAMES:
        raise UnknownPresetError(name, PRESET_NAMES)
    with resources.as_file(PRESET_DIR / f"{name}.toml") as path:
        return load_preset_file(path)
