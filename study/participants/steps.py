"""Completing a step that is not a trial: its answers validated, stored, and the
participant moved on.

A bad answer changes nothing. A submit for a step already done stores nothing
and returns the current view (a double submit stores one response); any other
step that is not the current one is a :class:`StepError`. Every write is one
transaction that first locks the participant's row, so two submits at once take
turns and the second sees the first's result; should a unique constraint still
be violated (the step stored meanwhile), the write rolls back and the current
view is returned.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from sqlalchemy.exc import IntegrityError
from sqlmodel import Session

from study.errors import AnswerError, StepError
from study.participants.participant_state import (
    current_of,
    move_on,
    participant_plan,
    plan_of,
    refuse_if_left,
    refuse_if_not_open,
    require_current,
    row_id,
    running_trial,
    study_of,
)
from study.participants.trials import end_trial
from study.participants.view import DescribeTask, view
from study.protocol.flow import Step, system_labels
from study.protocol.questionnaires import (
    validate_demographics,
    validate_likert,
    validate_preference,
    validate_ranking,
    validate_tlx,
)
from study.storage.tables import Participant, Ranking, Response, utc_now
from study.storage.transaction import committed, lock_participant

MAX_DEAD_ZONE = 0.9
"""The joystick page's largest dead zone, a fraction of full deflection
(web/static/input.js, MAX_DEAD_ZONE)."""


def complete_step(
    session: Session,
    participant: Participant,
    key: str,
    body: Mapping[str, Any],
    describe: DescribeTask | None = None,
) -> dict[str, Any]:
    """Submit the answers of step ``key`` and move on; returns the new view.

    Bodies by step kind: welcome, tutorial, finish ``{}``; consent
    ``{"consent": true}``; about_you the demographics (every field optional);
    joystick ``{"mapping": object | null, "dead_zone": number | null}`` (both
    optional); tlx and likert the ratings; ranking ``{"order": [labels, best
    first]}``; preference ``{"choice": label}``. A trial step is completed by its
    trial (:func:`study.participants.trials.finish_trial`), not here. Completing a tutorial
    ends its free practice trial if one still runs (abandoned: ended by the
    participant).
    """
    if not isinstance(body, Mapping):
        raise AnswerError("body", f"got {type(body).__name__}", "a JSON object of the step's answers")
    try:
        with committed(session):
            lock_participant(session, participant)
            _complete(session, participant, key, body)
    except IntegrityError:
        done = [step.key for step in participant_plan(session, participant)[: participant.step]]
        if key not in done:
            raise
    return view(session, participant, describe)


def check_step(session: Session, participant: Participant, key: str, body: Mapping[str, Any]) -> None:
    """Raise what :func:`complete_step` would raise for these answers, and store nothing
    (its work is rolled back): a caller that must act before a step completes (stop a
    tutorial's free practice) acts only on a submit that will be taken."""
    if not isinstance(body, Mapping):
        raise AnswerError("body", f"got {type(body).__name__}", "a JSON object of the step's answers")
    try:
        _complete(session, participant, key, body)
    finally:
        session.rollback()


def _complete(session: Session, participant: Participant, key: str, body: Mapping[str, Any]) -> None:
    study = study_of(session, participant)
    refuse_if_left(participant, study)
    refuse_if_not_open(participant, study)
    steps = plan_of(study, participant)
    if key in {step.key for step in steps[: participant.step]} and key not in participant.redo_steps:
        return
    step = require_current(current_of(steps, participant, running_trial(session, participant)), key)
    store = STORES.get(step.kind)
    if store is None:
        raise StepError(f"step {key!r} is a trial: it is done when its trial ends, not by a submit")
    now = utc_now()
    if store(session, participant, step, body):
        move_on(participant, steps, step.key, now)
    session.add(participant)


def _no_answers(body: Mapping[str, Any]) -> None:
    if body:
        raise AnswerError(
            ", ".join(sorted(map(str, body))), "this step takes no answers", "an empty object {}"
        )


def _keys_only(body: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
    extra = sorted(str(key) for key in body if key not in allowed)
    if extra:
        raise AnswerError(extra[0], "is not a question of this step", f"the keys {', '.join(allowed)}")


def _acknowledge(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    _no_answers(body)
    return True


def _finish(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    _no_answers(body)
    return False


def _consent(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    _keys_only(body, ("consent",))
    if body.get("consent") is not True:
        raise AnswerError("consent", "not given", "true (to take part you must consent)")
    participant.consented_at = utc_now()
    return True


def _about_you(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    answers = validate_demographics(body)
    for field, value in answers.items():
        setattr(participant, field, value)
    _store_response(session, participant, step, "demographics", answers)
    return True


def _joystick(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    _keys_only(body, ("mapping", "dead_zone"))
    mapping = check_mapping(body.get("mapping"))
    dead_zone = body.get("dead_zone")
    if dead_zone is not None:
        participant.dead_zone = check_dead_zone(dead_zone, "a number from 0 to {top}, or null")
    participant.mapping = mapping
    return True


def check_mapping(mapping: object) -> dict[str, Any] | None:
    """``mapping`` if it is an object (the joystick page's mapping: its shape is the
    web layer's to check) or None; else an :class:`AnswerError`."""
    if mapping is not None and not isinstance(mapping, dict):
        raise AnswerError(
            "mapping", f"got {type(mapping).__name__}", "an object (the joystick page's mapping) or null"
        )
    return mapping


def check_dead_zone(dead_zone: object, valid: str = "a number from 0 to {top}") -> float:
    """``dead_zone`` (a fraction of full deflection) if it is a number from 0 to
    :data:`MAX_DEAD_ZONE`; else an :class:`AnswerError` saying ``valid``."""
    if (
        isinstance(dead_zone, bool)
        or not isinstance(dead_zone, int | float)
        or not 0 <= dead_zone <= MAX_DEAD_ZONE
    ):
        raise AnswerError("dead_zone", "not a number in range", valid.format(top=MAX_DEAD_ZONE))
    return float(dead_zone)


def _tutorial(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    _no_answers(body)
    running = running_trial(session, participant)
    if running is not None and running.step_key == step.key:
        end_trial(session, running, "abandoned", utc_now(), reason="the participant continued")
    return True


def _questionnaire(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    answers = validate_tlx(body) if step.kind == "tlx" else validate_likert(body)
    _store_response(session, participant, step, step.kind, answers)
    return True


def _ranking(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    systems_by_label = {label: system for system, label in system_labels(participant.system_order).items()}
    offered = sorted(systems_by_label)
    if step.kind == "ranking":
        _keys_only(body, ("order",))
        chosen = validate_ranking(body.get("order"), offered)
    else:
        _keys_only(body, ("choice",))
        chosen = [validate_preference(body.get("choice"), offered)]
    session.add(
        Ranking(
            participant_id=row_id(participant),
            preset_version=participant.preset_version,
            step_key=step.key,
            kind=step.kind,
            systems=[systems_by_label[label] for label in chosen],
        )
    )
    session.flush()
    return True


StoreStep = Callable[[Session, Participant, Step, Mapping[str, Any]], bool]
STORES: dict[str, StoreStep] = {
    "welcome": _acknowledge,
    "consent": _consent,
    "about_you": _about_you,
    "joystick": _joystick,
    "tutorial": _tutorial,
    "tlx": _questionnaire,
    "likert": _questionnaire,
    "ranking": _ranking,
    "preference": _ranking,
    "finish": _finish,
}
"""Step kind -> validate and store its answers; returns whether the step is done (the
finish step never is: it is the end)."""


def _store_response(
    session: Session, participant: Participant, step: Step, instrument: str, answers: Mapping[str, Any]
) -> None:
    session.add(
        Response(
            participant_id=row_id(participant),
            preset_version=participant.preset_version,
            step_key=step.key,
            instrument=instrument,
            block=step.block,
            system=step.system,
            task=step.task,
            answers=dict(answers),
        )
    )
    session.flush()
