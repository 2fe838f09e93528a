"""A participant's plan: every step of the study, in order, from a preset and the
participant's system and task orders.

welcome → consent → about-you (optional demographics) → joystick check → the
blocks → the ranking or preference (if the preset ends with one) → finish.
A block is one task with one system, in the participant's orders (tasks outer,
systems inner): the system's tutorial (the preset's ``tutorial``: the first time
the system comes, or in every task's block of it, or never), the practice
trials, the recorded trials, then the preset's questionnaires for that task and
system.

Step keys ("b3-trial-2") are stable: the same preset and orders give the same
plan, so a participant's progress is the index of a step in it.
"""

from __future__ import annotations

import string
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from study.errors import PlanError
from study.protocol.presets import MAX_SYSTEMS, Preset, SystemSpec, TaskSpec

PRACTICE_SCENE = "practice"
"""The scene of a tutorial's free practice (scenes/tasks/practice.py)."""

StepKind = Literal[
    "welcome",
    "consent",
    "about_you",
    "joystick",
    "tutorial",
    "trial",
    "tlx",
    "likert",
    "ranking",
    "preference",
    "finish",
]
TrialKind = Literal["practice", "recorded", "free"]


@dataclass(frozen=True)
class Step:
    """One step of a participant's plan.

    ``system`` is the real system name (pages show its label, :func:`system_labels`);
    ``task`` the scene a trial of this step runs in (a tutorial's: the practice
    scene); ``trial_kind`` the kind of the trials it opens ("free" for a
    tutorial's); ``index`` counts trials of one kind within the block, from 1;
    ``scene_options`` go to the scene; ``modes`` are the system's modes, the
    first the one a trial starts in.
    """

    key: str
    kind: StepKind
    block: int | None = None
    system: str | None = None
    task: str | None = None
    trial_kind: TrialKind | None = None
    index: int | None = None
    scene_options: dict[str, Any] = field(default_factory=dict)
    modes: tuple[str, ...] = ()


def _check_order(what: str, order: Sequence[str], valid: tuple[str, ...]) -> None:
    if isinstance(order, str) or sorted(order) != sorted(valid):
        raise PlanError(f"{what} {list(order)!r} is not an order of the preset's {', '.join(valid)}")


def _block(preset: Preset, number: int, task: TaskSpec, system: SystemSpec, tutorial: bool) -> list[Step]:
    prefix = f"b{number}"
    base = Step(
        key=prefix, kind="trial", block=number, system=system.name, task=task.scene, modes=tuple(system.modes)
    )
    steps = []
    if tutorial:
        steps.append(
            replace(base, key=f"{prefix}-tutorial", kind="tutorial", task=PRACTICE_SCENE, trial_kind="free")
        )
    steps += [
        replace(base, key=f"{prefix}-practice-{i}", trial_kind="practice", index=i)
        for i in range(1, preset.practice_trials + 1)
    ]
    options = task.trial_options or [{}] * preset.recorded_trials
    steps += [
        replace(base, key=f"{prefix}-trial-{i}", trial_kind="recorded", index=i, scene_options=dict(chosen))
        for i, chosen in enumerate(options, start=1)
    ]
    steps += [replace(base, key=f"{prefix}-{name}", kind=name) for name in preset.questionnaires_per_block]
    return steps


def plan(preset: Preset, system_order: Sequence[str], task_order: Sequence[str]) -> list[Step]:
    """Every step of a participant who meets the systems in ``system_order`` and the
    tasks in ``task_order`` (each an order of all of the preset's)."""
    _check_order("system_order", system_order, preset.system_names)
    _check_order("task_order", task_order, preset.task_names)
    steps = [
        Step("welcome", "welcome"),
        Step("consent", "consent"),
        Step("about-you", "about_you"),
        Step("joystick", "joystick"),
    ]
    met: set[tuple[str, ...]] = set()
    blocks = [(task, system) for task in task_order for system in system_order]
    for number, (task, system) in enumerate(blocks, start=1):
        met_as = (system,) if preset.tutorial == "first-time" else (task, system)
        tutorial = preset.tutorial != "none" and met_as not in met
        steps += _block(preset, number, preset.task(task), preset.system(system), tutorial)
        met.add(met_as)
    if preset.final is not None:
        steps.append(Step(preset.final, preset.final))
    steps.append(Step("finish", "finish"))
    return steps


def system_labels(system_order: Sequence[str]) -> dict[str, str]:
    """Real system name → the neutral label a participant sees: "System A" is the
    first system they meet, "System B" the second, …"""
    if isinstance(system_order, str) or len(set(system_order)) != len(system_order):
        raise PlanError(f"system_order must be distinct system names, got {system_order!r}")
    if len(system_order) > MAX_SYSTEMS:
        raise PlanError(f"at most {MAX_SYSTEMS} systems can be labelled, got {len(system_order)}")
    return {
        name: f"System {letter}" for name, letter in zip(system_order, string.ascii_uppercase, strict=False)
    }
