"""A recorded trial, run again: the same scene, system, settings and seed, and the logged
joystick samples, tick by tick.

A trial's log holds, for every control tick, the joystick sample the control
system took (study/ticklog.py: the axes bit-exact, the buttons held, whether
anyone was at the stick). The simulation is deterministic, so a fresh
Teleoperation reset with the trial's seed and noise and ticked with those
samples goes through the same states: the re-simulated pinch path is the
logged one (to the float32 it is stored in). ``drive_lines`` turns a log into
`pointandgo drive` input that runs the trial again the same way.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Protocol

from controllers import MODES, ControllerError, ControlSettings, ControlSystem, JoystickSample, make_system
from scenes import make_scene
from server.teleop import CONTROL_DT_S, Teleoperation, Tick
from study.participants.trials import IDENTITY_SETTING, guides_shown

Record = Mapping[str, Any]
CONTROL_FIELDS = tuple(f.name for f in fields(ControlSettings))


class ReplayError(ValueError):
    """A log that cannot be re-simulated (not a trial's ticks from its start, in order)."""


class SystemChangedError(ReplayError, ControllerError):
    """The control system a trial ran with is not the one installed now (SCL's weights
    differ): a replay would not be the trial's run. A ControllerError too, so every
    place that reports a system it cannot build reports this."""


class TrialFields(Protocol):
    """What replay reads of a trial (a ``study.storage.tables.Trial`` row has it)."""

    task: str
    system: str
    seed: int
    modes: list[str]
    scene_options: dict[str, Any]
    settings: dict[str, Any]


@dataclass(frozen=True)
class ReplaySpec:
    """Everything a trial's run depends on besides its input: the ``scene`` and its
    ``scene_options``, the ``system`` with its ``modes`` and ``control`` settings
    (ControlSettings fields), the scene ``seed``, the start ``noise``, the
    control period ``control_dt_s`` [s] and the system's recorded ``identity``
    (``ControlSystem.identity``; empty: none recorded, as by a hand-written system's
    trial before issue 18, which took a stick held through a mode switch at once). A
    run of this version records ``controllers.system_identity``. ``guides``: whether the
    participant's view drew the control system's guide arrows (a playback shows what
    they saw: a study trial of this version drew none, an older one Point and Go's)."""

    scene: str
    system: str
    seed: int
    noise: bool = True
    modes: tuple[str, ...] = MODES
    scene_options: dict[str, Any] = field(default_factory=dict)
    control: dict[str, float] = field(default_factory=dict)
    control_dt_s: float = CONTROL_DT_S
    identity: dict[str, str] = field(default_factory=dict)
    guides: bool = True

    @classmethod
    def of_trial(cls, trial: TrialFields) -> ReplaySpec:
        """The spec of a stored trial: ``Trial.settings`` holds the control settings
        (ControlSettings field names; ``alpha_deg`` is taken too), ``start_noise``,
        the system's identity (:data:`IDENTITY_SETTING`) and whether its view drew the
        guide arrows (``guides_shown``)."""
        settings = dict(trial.settings)
        if "alpha_deg" in settings and "alpha_rad" not in settings:
            settings["alpha_rad"] = math.radians(settings["alpha_deg"])
        return cls(
            scene=trial.task,
            system=trial.system,
            seed=trial.seed,
            noise=bool(settings.get("start_noise", True)),
            modes=tuple(trial.modes),
            scene_options=dict(trial.scene_options),
            control={name: settings[name] for name in CONTROL_FIELDS if name in settings},
            identity=dict(settings.get(IDENTITY_SETTING, {})),
            guides=guides_shown(settings),
        )


def spec_system(spec: ReplaySpec) -> ControlSystem:
    """The control system the trial ran with, as it was: run as its recorded identity
    says where this version has the behaviour (``ControlSystem.run_as``: a trial
    recorded before issue 18 takes a stick held through a mode switch at once), and
    ReplayError if what it depends on (SCL's weights) is not what the trial recorded."""
    system = make_system(spec.system, ControlSettings(**spec.control), modes=spec.modes, scene=spec.scene)
    try:
        recorded = system.stated_identity(spec.identity)
    except ControllerError as error:
        raise SystemChangedError(
            f"the trial ran {spec.system} with {_described(spec.identity)}: {error}"
        ) from None
    system.run_as(recorded)
    if not spec.identity:  # nothing recorded but what run_as has taken: nothing to check
        return system
    if system.identity != recorded:
        raise SystemChangedError(
            f"the trial ran {spec.system} with {_described(recorded)}; this installation has "
            f"{_described(system.identity)}, so a replay would not be the trial's run"
        )
    return system


def _described(identity: Mapping[str, str]) -> str:
    return ", ".join(f"{key} {value}" for key, value in sorted(identity.items())) or "nothing recorded"


def sample_of(record: Record) -> JoystickSample:
    """The joystick sample a logged tick took."""
    x, y, twist = record["axes"]
    return JoystickSample(x, y, twist, frozenset(record["buttons"]), record.get("present", True))


def resimulate(trial: ReplaySpec | TrialFields, records: Sequence[Record]) -> list[Tick]:
    """The trial run again: its start (tick 0), then one tick per logged record after it,
    each with that record's joystick sample."""
    spec = trial if isinstance(trial, ReplaySpec) else ReplaySpec.of_trial(trial)
    _check_ticks(records)
    teleop = Teleoperation(make_scene(spec.scene, **spec.scene_options), spec_system(spec), spec.control_dt_s)
    ticks = [teleop.reset(seed=spec.seed, noise=spec.noise)]
    ticks += [teleop.tick(sample_of(record)) for record in records[1:]]
    return ticks


def replay_error_m(trial: ReplaySpec | TrialFields, records: Sequence[Record]) -> float:
    """The largest distance between a logged pinch position and the re-simulated one [m]."""
    ticks = resimulate(trial, records)
    return max(
        math.dist(tick.pinch_pos, record["pinch_pos"]) for tick, record in zip(ticks, records, strict=True)
    )


def drive_lines(records: Sequence[Record], control_dt_s: float = CONTROL_DT_S) -> list[dict[str, Any]]:
    """`pointandgo drive` input lines that give each tick after the start the logged
    sample: a line at the start of every tick whose sample differs from the one
    before or has buttons down (a button held over ticks is on each of their lines)."""
    _check_ticks(records)
    lines: list[dict[str, Any]] = []
    previous = None
    for record in records[1:]:
        sample = sample_of(record)
        if sample != previous or sample.buttons:
            line: dict[str, Any] = {
                "t": round((record["tick"] - 1) * control_dt_s, 9),
                "axes": list(record["axes"]),
            }
            if sample.buttons:
                line["buttons"] = sorted(sample.buttons)
            if not sample.present:
                line["present"] = False
            lines.append(line)
        previous = sample
    return lines


def _check_ticks(records: Sequence[Record]) -> None:
    if not records:
        raise ReplayError("a trial's log starts with its start (tick 0); this one is empty")
    for index, record in enumerate(records):
        if record.get("tick", index) != index:
            tick = record["tick"]
            raise ReplayError(
                f"record {index + 1} is tick {tick}: a log to replay holds every tick from 0, in order"
            )
