"""Editing a study's settings (the numbers every trial runs with, and whether each
participant meets the tasks in the paper's order or a shuffled one), which is
allowed until the first participant has started.

A participant has *started* once they have done their first step (the welcome):
``Participant.step > 0``. From then on what they did ran
with the settings as they were, so a change would mix two protocols in one study.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, get_args

from pydantic import ValidationError
from sqlmodel import Session, col, select

from study.accounts.audit import record
from study.participants.actions import ActionError, Actor
from study.participants.enrolment import tasks_for
from study.protocol.presets import Preset, StudySettings
from study.storage.tables import Participant, Study
from study.storage.transaction import committed, lock_study

TASK_ORDERS: tuple[str, ...] = get_args(Preset.model_fields["task_order"].annotation)
"""How participants meet the tasks: "paper" (in the preset's order) or "shuffled"."""
SETTING_KEYS = (*StudySettings.model_fields, "task_order")
"""The keys of ``Study.settings``: the fields of StudySettings and ``task_order``."""


def started_participants(session: Session, study: Study) -> list[str]:
    """The codes of the study's participants who have started (done their first step)."""
    return list(
        session.exec(
            select(Participant.code)
            .where(col(Participant.study_id) == study.id, col(Participant.step) > 0)
            .order_by(col(Participant.id))
        )
    )


def settings_editable(session: Session, study: Study) -> str | None:
    """Why the study's settings can no longer change, or None while they can."""
    if study.closed_at is not None:
        return f"study {study.id} is closed: its settings can no longer change"
    started = started_participants(session, study)
    if started:
        return (
            f"study {study.id}'s settings can no longer change: {', '.join(started)} "
            "started (a participant has started once they have done their first step, the welcome)"
        )
    return None


def edit_settings(session: Session, study: Study, changes: Mapping[str, Any], *, actor: Actor) -> Study:
    """Change some of ``study``'s settings (``changes``: keys of :data:`SETTING_KEYS`),
    validated as a preset's are. Refused once the first participant has started, and
    for a closed study. A new ``task_order`` re-orders the tasks of the participants
    already enrolled (none has started). Audited as ``study.settings`` with the
    changed values before and after; a change that changes nothing stores nothing."""
    unknown = sorted(str(key) for key in changes if key not in SETTING_KEYS)
    if unknown:
        raise SettingsError({unknown[0]: f"not a setting; the settings: {', '.join(SETTING_KEYS)}"})
    with committed(session):
        lock_study(session, study)
        refusal = settings_editable(session, study)
        if refusal is not None:
            raise ActionError(refusal)
        merged = {**study.settings, **changes}
        new = _validated(merged)
        changed = sorted(key for key in SETTING_KEYS if new[key] != study.settings.get(key))
        if not changed:
            return study
        before = {key: study.settings.get(key) for key in changed}
        study.settings = new
        if "task_order" in changed:
            _reorder_tasks(session, study, new["task_order"])
        session.add(study)
        record(
            session,
            actor=actor,
            action="study.settings",
            study_id=study.id,
            before=before,
            after={key: new[key] for key in changed},
        )
    return study


class SettingsError(ActionError):
    """Settings that cannot be saved. ``problems`` maps each refused key to what it
    may hold and what it got, in words without the key ("a number above 0 and at
    most 0.5, got 100"), so that a form can put its own label in front."""

    def __init__(self, problems: Mapping[str, str]) -> None:
        self.problems = dict(problems)
        super().__init__("; ".join(f"{key}: {problem}" for key, problem in self.problems.items()))


def valid_values(key: str, settings: Mapping[str, Any]) -> str:
    """What the setting ``key`` may hold, in words, read from StudySettings' bounds
    (``settings``: the other values, for a bound that depends on them)."""
    field = StudySettings.model_fields[key]
    if field.annotation is bool:
        return "true or false"
    words = []
    for bound in field.metadata:
        for name, phrase in (("gt", "above"), ("ge", "at least"), ("lt", "below"), ("le", "at most")):
            limit = getattr(bound, name, None)
            if limit is not None:
                words.append(f"{phrase} {limit:g}")
    if key == "pause_threshold_s":
        words.append(f"below the trial time limit ({_shown(settings.get('trial_time_limit_s'))} s)")
    return "a number " + " and ".join(words)


def _shown(value: Any) -> str:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return f"{value:g}"
    return repr(value)[:40]


def _validated(merged: Mapping[str, Any]) -> dict[str, Any]:
    numbers = {key: value for key, value in merged.items() if key != "task_order"}
    problems: dict[str, str] = {}
    try:
        checked = StudySettings.model_validate(numbers)
    except ValidationError as error:
        for problem in error.errors(include_url=False):
            # A field's own bound names the field; the model's rule (a pause within a trial) says which.
            key = str(problem["loc"][0]) if problem["loc"] else str(problem.get("ctx", {}).get("field"))
            problems.setdefault(key, f"{valid_values(key, numbers)}, got {_shown(numbers.get(key))}")
    # The model checks a pause against the time limit only once every field is right:
    # said now too, so that one save shows every problem.
    pause, limit = numbers.get("pause_threshold_s"), numbers.get("trial_time_limit_s")
    if (
        problems
        and not {"pause_threshold_s", "trial_time_limit_s"} & set(problems)
        and isinstance(pause, int | float)
        and isinstance(limit, int | float)
        and pause >= limit
    ):
        problems["pause_threshold_s"] = f"{valid_values('pause_threshold_s', numbers)}, got {_shown(pause)}"
    task_order = merged.get("task_order")
    if task_order not in TASK_ORDERS:
        problems["task_order"] = f"one of {', '.join(TASK_ORDERS)}, got {_shown(task_order)}"
    if problems:
        raise SettingsError(problems)
    return {**checked.model_dump(mode="json"), "task_order": task_order}


def _reorder_tasks(session: Session, study: Study, task_order: str) -> None:
    study.protocol = {**study.protocol, "task_order": task_order}
    preset = Preset.from_protocol(study.protocol)
    for participant in session.exec(select(Participant).where(col(Participant.study_id) == study.id)):
        participant.task_order = tasks_for(study, preset, participant.code)
        session.add(participant)
