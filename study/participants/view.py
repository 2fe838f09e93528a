"""What a participant's page shows of where they are, JSON-ready and blind: systems
appear only by their labels (System A, B, …), never by name."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from sqlmodel import Session, col, select

from study.participants.participant_state import current_of, plan_of, running_trial, step_number, study_of
from study.protocol.flow import Step, system_labels
from study.protocol.presets import ONE_MODE_SYSTEMS
from study.storage.tables import Participant, Trial

DescribeTask = Callable[[str, Mapping[str, Any]], str]
"""(scene name, scene options) -> the task's instruction for the participant. The
server builds it from :mod:`scenes` (which :mod:`study` may not import)."""

TITLES = {
    "welcome": "Welcome",
    "consent": "Consent",
    "about_you": "About you",
    "joystick": "Your joystick",
    "ranking": "Rank the systems",
    "preference": "The system you prefer",
    "finish": "Thank you",
}
"""Titles of the steps that are about no system."""

SYSTEM_TITLES = {
    "tutorial": "{label}: how it works",
    "tlx": "{label}: how demanding it was",
    "likert": "{label}: what you think of it",
}
"""Titles of the steps about one system (by its label) other than its trials."""


def view(session: Session, participant: Participant, describe: DescribeTask | None = None) -> dict[str, Any]:
    """What the participant's page shows.

    ``{"code", "status", "number" (1-based: the current step's place in the plan;
    a step queued again shows its own place), "total", "step": {"key", "kind",
    "title", "block", "system" (label or None), "task" (scene name or None),
    "trial_kind", "index", "modes" (the modes the participant switches between:
    none for a system without modes, whose one mode's name would name it),
    "instruction" (from ``describe``, else None), "time_limit_s" (trial steps:
    [s]; None for free practice and other steps)}, "labels" (every system's
    label, in label order), "trial": {"id", "kind", "outcome", "attempt"} of the
    current step's latest trial, or None, "redo": whether the current step runs
    again because an experimenter marked its trial invalid (the page says so before
    the trial)}``.
    """
    study = study_of(session, participant)
    steps = plan_of(study, participant)
    labels = system_labels(participant.system_order)
    step = current_of(steps, participant, running_trial(session, participant))
    latest = session.exec(
        select(Trial)
        .where(col(Trial.participant_id) == participant.id, col(Trial.step_key) == step.key)
        .order_by(col(Trial.attempt).desc())
    ).first()
    label = None if step.system is None else labels[step.system]
    return {
        "code": participant.code,
        "status": participant.status,
        "number": step_number(steps, step),
        "total": len(steps),
        "step": {
            "key": step.key,
            "kind": step.kind,
            "title": _title(step, steps, label),
            "block": step.block,
            "system": label,
            "task": step.task,
            "trial_kind": step.trial_kind,
            "index": step.index,
            "modes": [] if step.system in ONE_MODE_SYSTEMS else list(step.modes),
            "instruction": None
            if describe is None or step.task is None
            else describe(step.task, step.scene_options),
            "time_limit_s": study.settings["trial_time_limit_s"] if step.kind == "trial" else None,
        },
        "labels": sorted(labels.values()),
        "trial": None
        if latest is None
        else {"id": latest.id, "kind": latest.kind, "outcome": latest.outcome, "attempt": latest.attempt},
        "redo": step.key in participant.redo_steps,
    }


def _title(step: Step, steps: list[Step], label: str | None) -> str:
    if step.kind in TITLES:
        return TITLES[step.kind]
    if step.kind in SYSTEM_TITLES:
        return SYSTEM_TITLES[step.kind].format(label=label)
    of_kind = sum(other.block == step.block and other.trial_kind == step.trial_kind for other in steps)
    what = "practice trial" if step.trial_kind == "practice" else "trial"
    return f"{label}: {what} {step.index} of {of_kind}"
