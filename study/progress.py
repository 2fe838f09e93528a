"""The participant flow on the database: where a participant is, what their page
shows, and the state machine that moves them on.

A participant's plan (:func:`study.flow.plan`) is fixed by the study's stored
protocol and their system and task orders; ``Participant.step`` is the index of
their current step in it. The rules:

- Reopening the link at any time returns the exact step (the state is only in
  the database).
- A step is completed by submitting its answers; the answers are validated
  first and a bad one changes nothing. A submit for a step already done stores
  nothing and returns the current view (a double submit stores one response);
  any other step that is not the current one is a :class:`StepError`.
- A trial step is done when its trial ends with success or timeout. A trial
  cut off (closed tab, dropped network, server restart) is interrupted: the step
  stays, and the next start runs it again as attempt + 1 with a new seed, drawn
  like the first from the study's seed (the participant has seen the first
  start pose; a fresh one from the same start-noise distribution keeps the
  trial a fair draw of its condition). Seeds are a fixed function of the study's
  seed, the participant, the step and the attempt, so a study replays exactly.
- Every write is one transaction that first locks the participant's row (an
  UPDATE of ``last_seen_at``): two submits at once, from two tabs or two server
  workers, take turns, and the second sees the first's result. Should a unique
  constraint still be violated (the step stored meanwhile), the write rolls
  back and the current view is returned.

The view is blind: systems appear only by their labels (System A, B, …).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from datetime import datetime
from typing import Any

from sqlalchemy.exc import IntegrityError
from sqlmodel import Session, col, func, select

from study.enrolment import LEFT_STATUSES, committed, derive_seed, lock_participant
from study.errors import AnswerError, StepError, StudyError
from study.flow import Step, plan, system_labels
from study.metrics import TrialMetrics
from study.presets import Preset
from study.questionnaires import (
    validate_demographics,
    validate_likert,
    validate_preference,
    validate_ranking,
    validate_tlx,
)
from study.tables import (
    TRIAL_OUTCOMES,
    Participant,
    Ranking,
    Response,
    Study,
    TickBatch,
    Trial,
    TrialEvent,
    utc_now,
)

DescribeTask = Callable[[str, Mapping[str, Any]], str]
"""(scene name, scene options) -> the task's instruction for the participant. The
server builds it from :mod:`scenes` (which :mod:`study` may not import)."""

ENDED_OUTCOMES = tuple(outcome for outcome in TRIAL_OUTCOMES if outcome != "running")
ADVANCING_OUTCOMES = ("success", "timeout")
"""A practice or recorded trial that ends so completes its step; any other end leaves it to run again."""

DEMOGRAPHIC_FIELDS = ("age", "gender", "handedness", "robot_experience", "joystick_experience")
MAX_DEAD_ZONE = 0.9
"""The joystick page's largest dead zone (web/static/input.js, MAX_DEAD_ZONE)."""


class UnknownParticipantError(StudyError, LookupError):
    """No participant has this link token."""


class ParticipantClosedError(StepError):
    """The participant has withdrawn or been excluded: their link changes nothing any more."""


class TrialError(StudyError):
    """A trial that cannot be started or ended as asked; the message says what can."""


def participant_by_token(session: Session, token: str) -> Participant:
    """The participant whose link carries ``token``."""
    participant = session.exec(select(Participant).where(col(Participant.token) == token)).first()
    if participant is None:
        raise UnknownParticipantError("This link is not valid: no participant has it")
    return participant


def participant_plan(session: Session, participant: Participant) -> list[Step]:
    """Every step of the participant's session, in order."""
    return _plan(_study(session, participant), participant)


def current_step(session: Session, participant: Participant) -> Step:
    """The step the participant is at (with real system names: the experimenter's view)."""
    return participant_plan(session, participant)[participant.step]


def running_trial(session: Session, participant: Participant) -> Trial | None:
    """The participant's trial that is running now, if any (at most one is)."""
    return session.exec(
        select(Trial).where(col(Trial.participant_id) == participant.id, col(Trial.outcome) == "running")
    ).first()


def view(session: Session, participant: Participant, describe: DescribeTask | None = None) -> dict[str, Any]:
    """What the participant's page shows, JSON-ready and blind (labels, never system names).

    ``{"code", "status", "number" (1-based), "total", "step": {"key", "kind",
    "title", "block", "system" (label or None), "task" (scene name or None),
    "trial_kind", "index", "modes", "instruction" (from ``describe``, else
    None), "time_limit_s" (trial steps: [s]; None for free practice and other
    steps)}, "labels" (every system's label, in label order), "trial": {"id",
    "kind", "outcome", "attempt"} of the current step's latest trial, or None}``.
    """
    study = _study(session, participant)
    steps = _plan(study, participant)
    labels = system_labels(participant.system_order)
    step = steps[participant.step]
    latest = session.exec(
        select(Trial)
        .where(col(Trial.participant_id) == participant.id, col(Trial.step_key) == step.key)
        .order_by(col(Trial.attempt).desc())
    ).first()
    return {
        "code": participant.code,
        "status": participant.status,
        "number": participant.step + 1,
        "total": len(steps),
        "step": _step_view(step, steps, labels, study.settings, describe),
        "labels": sorted(labels.values()),
        "trial": None
        if latest is None
        else {"id": latest.id, "kind": latest.kind, "outcome": latest.outcome, "attempt": latest.attempt},
    }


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
    trial (:func:`finish_trial`), not here. Completing a tutorial ends its free
    practice trial if one still runs (abandoned: ended by the participant).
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


def start_trial(session: Session, participant: Participant, key: str) -> Trial:
    """The trial of the current step ``key`` (a trial step, or a tutorial's free
    practice): the one running, else a new one with the next attempt number.

    ``Trial.settings`` holds everything a run (and its replay) needs:
    ``controllers.ControlSettings`` fields (``alpha_rad``, and
    ``linear_speed_m_s`` and ``angular_speed_rad_s``: the study's caps times the
    participant's speed scale), ``dead_zone``, ``speed_scale``, ``start_noise``,
    ``time_limit_s`` ([s]; None for free practice) and ``pause_threshold_s`` [s].
    The live session stores the trial's "start" event itself (tick 0).
    """
    try:
        with committed(session):
            now = lock_participant(session, participant)
            _refuse_if_left(participant)
            study = _study(session, participant)
            step = _require_current(_plan(study, participant), participant.step, key)
            if step.kind not in ("trial", "tutorial"):
                raise TrialError(
                    f"step {key!r} is a {step.kind} step and has no trial; trials run in trial and"
                    " tutorial steps"
                )
            running = running_trial(session, participant)
            if running is None:
                return _new_trial(session, study, participant, step, now)
            if running.step_key != key:
                raise TrialError(
                    f"trial {running.id} of step {running.step_key!r} is still running; end it first"
                )
            return running
    except IntegrityError:
        started = running_trial(session, participant)
        if started is None or started.step_key != key:
            raise
        return started


def finish_trial(
    session: Session,
    trial_id: int,
    outcome: str,
    metrics: TrialMetrics | None = None,
    *,
    reason: str | None = None,
    ticks: int | None = None,
) -> Trial:
    """End a running trial with ``outcome`` and its ``metrics`` (computed from its stored ticks).

    A practice or recorded trial that ends with success or timeout completes its
    step; interrupted, abandoned or invalidated leaves the step to run again. A
    trial that has already ended is returned as it is (the first end wins: a
    trial's own end and a reaper may race). An interruption is stored as an
    event at the trial's last stored tick (a timeout's event comes from the live
    session, with its ticks).
    """
    if outcome not in ENDED_OUTCOMES:
        raise TrialError(f"outcome: one of {', '.join(ENDED_OUTCOMES)}, got {outcome!r}")
    if ticks is not None and (isinstance(ticks, bool) or ticks < 0):
        raise TrialError(f"ticks: a whole number >= 0, got {ticks!r}")
    with committed(session):
        trial = session.get(Trial, trial_id)
        if trial is None:
            raise TrialError(f"no trial has id {trial_id}")
        participant = session.get(Participant, trial.participant_id)
        assert participant is not None  # the foreign key
        now = lock_participant(session, participant)
        session.refresh(trial)
        if trial.outcome == "running":
            _end(session, trial, outcome, now, reason=reason, ticks=ticks, metrics=metrics)
            if outcome in ADVANCING_OUTCOMES and trial.kind != "free":
                steps = participant_plan(session, participant)
                if steps[participant.step].key == trial.step_key:
                    _advance(participant, steps, now)
    return trial


def interrupt_running(session: Session, reason: str) -> int:
    """Mark every running trial interrupted (at server start: their sessions died with
    the last server); returns how many were. Each runs again at its participant's
    next start."""
    with committed(session):
        now = utc_now()
        running = list(session.exec(select(Trial).where(col(Trial.outcome) == "running")))
        for trial in running:
            _end(session, trial, "interrupted", now, reason=reason)
    return len(running)


def _stored_id(row: Participant | Trial) -> int:
    assert row.id is not None  # flushed or loaded
    return row.id


def _plan(study: Study, participant: Participant) -> list[Step]:
    return plan(Preset.from_protocol(study.protocol), participant.system_order, participant.task_order)


def _study(session: Session, participant: Participant) -> Study:
    study = session.get(Study, participant.study_id)
    assert study is not None  # the foreign key
    return study


def _refuse_if_left(participant: Participant) -> None:
    if participant.status in LEFT_STATUSES:
        raise ParticipantClosedError(
            f"participant {participant.code} is {participant.status}: this link changes nothing any more"
        )


def _require_current(steps: list[Step], at: int, key: str) -> Step:
    step = steps[at]
    if key != step.key:
        raise StepError(
            f"step {key!r} is not the current step; the current step is {step.key!r} ({step.kind})"
        )
    return step


def _complete(session: Session, participant: Participant, key: str, body: Mapping[str, Any]) -> None:
    _refuse_if_left(participant)
    steps = participant_plan(session, participant)
    if key in {step.key for step in steps[: participant.step]}:
        return
    step = _require_current(steps, participant.step, key)
    now = utc_now()
    store = STORES.get(step.kind)
    if store is None:
        raise StepError(f"step {key!r} is a trial: it is done when its trial ends, not by a submit")
    if store(session, participant, step, body):
        _advance(participant, steps, now)
    session.add(participant)


def _advance(participant: Participant, steps: list[Step], now: datetime) -> None:
    participant.step += 1
    if participant.status == "enrolled":
        participant.status = "active"
    if steps[participant.step].kind == "finish":
        participant.status = "finished"
        participant.finished_at = now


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
        raise AnswerError("consent", f"got {body.get('consent')!r}", "true (to take part you must consent)")
    participant.consented_at = utc_now()
    return True


def _about_you(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    answers = validate_demographics(body)
    for field in DEMOGRAPHIC_FIELDS:
        setattr(participant, field, answers.get(field))
    _store_response(session, participant, step, "demographics", answers)
    return True


def _joystick(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    _keys_only(body, ("mapping", "dead_zone"))
    mapping = body.get("mapping")
    if mapping is not None and not isinstance(mapping, dict):
        raise AnswerError(
            "mapping", f"got {type(mapping).__name__}", "an object (the joystick page's mapping) or null"
        )
    dead_zone = body.get("dead_zone")
    if dead_zone is not None:
        if (
            isinstance(dead_zone, bool)
            or not isinstance(dead_zone, int | float)
            or not 0 <= dead_zone <= MAX_DEAD_ZONE
        ):
            raise AnswerError(
                "dead_zone", f"got {dead_zone!r}", f"a number from 0 to {MAX_DEAD_ZONE}, or null"
            )
        participant.dead_zone = float(dead_zone)
    participant.mapping = mapping
    return True


def _tutorial(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    _no_answers(body)
    running = running_trial(session, participant)
    if running is not None and running.step_key == step.key:
        _end(session, running, "abandoned", utc_now(), reason="the participant continued")
    return True


def _questionnaire(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    answers = validate_tlx(body) if step.kind == "tlx" else validate_likert(body)
    _store_response(session, participant, step, step.kind, answers)
    return True


def _ranking(session: Session, participant: Participant, step: Step, body: Mapping[str, Any]) -> bool:
    labels = system_labels(participant.system_order)
    systems_by_label = {label: system for system, label in labels.items()}
    offered = sorted(systems_by_label)
    if step.kind == "ranking":
        _keys_only(body, ("order",))
        chosen = validate_ranking(body.get("order"), offered)
    else:
        _keys_only(body, ("choice",))
        chosen = [validate_preference(body.get("choice"), offered)]
    session.add(
        Ranking(
            participant_id=_stored_id(participant),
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
            participant_id=_stored_id(participant),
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


def _new_trial(session: Session, study: Study, participant: Participant, step: Step, now: datetime) -> Trial:
    earlier = session.exec(
        select(func.count()).where(
            col(Trial.participant_id) == participant.id, col(Trial.step_key) == step.key
        )
    ).one()
    attempt = earlier + 1
    free = step.trial_kind == "free"
    settings = study.settings
    if step.system is None or step.block is None or step.task is None or step.trial_kind is None:
        raise TrialError(f"step {step.key!r} ({step.kind}) names no system, block, task and kind of trial")
    trial = Trial(
        participant_id=_stored_id(participant),
        preset_version=participant.preset_version,
        step_key=step.key,
        block=step.block,
        system=step.system,
        task=step.task,
        kind=step.trial_kind,
        index=attempt if step.index is None else step.index,
        attempt=attempt,
        seed=derive_seed(study.seed, participant.code, step.key, attempt),
        scene_options=dict(step.scene_options),
        modes=list(step.modes),
        settings={
            "alpha_rad": math.radians(settings["alpha_deg"]),
            "linear_speed_m_s": settings["linear_speed_m_s"] * participant.speed_scale,
            "angular_speed_rad_s": settings["angular_speed_rad_s"] * participant.speed_scale,
            "dead_zone": participant.dead_zone,
            "speed_scale": participant.speed_scale,
            "start_noise": settings["start_noise"],
            "time_limit_s": None if free else settings["trial_time_limit_s"],
            "pause_threshold_s": settings["pause_threshold_s"],
        },
        started_at=now,
    )
    session.add(trial)
    session.flush()
    if participant.status == "enrolled":
        participant.status = "active"
    session.add(participant)
    session.flush()
    return trial


def _end(
    session: Session,
    trial: Trial,
    outcome: str,
    now: datetime,
    *,
    reason: str | None = None,
    ticks: int | None = None,
    metrics: TrialMetrics | None = None,
) -> None:
    trial.outcome = outcome
    trial.outcome_reason = reason
    trial.ended_at = now
    if ticks is not None:
        trial.ticks = ticks
    if metrics is not None:
        trial.completion_time_s = metrics.completion_time_s
        trial.mode_switches = metrics.mode_switches
        trial.pauses = metrics.pauses
        trial.path_length_m = metrics.path_length_m
        trial.time_in_mode_s = dict(metrics.time_in_mode_s)
        trial.pause_threshold_s = trial.settings.get("pause_threshold_s")
    if outcome == "interrupted":
        tick, t = _last_tick(session, trial)
        session.add(
            TrialEvent(
                trial_id=_stored_id(trial),
                preset_version=trial.preset_version,
                tick=tick,
                t=t,
                kind=outcome,
                detail={} if reason is None else {"reason": reason},
            )
        )
    session.add(trial)
    session.flush()


def _last_tick(session: Session, trial: Trial) -> tuple[int, float]:
    """The index and simulated time [s] of the trial's last stored tick (0, 0.0 if none is)."""
    last = session.exec(
        select(TickBatch).where(col(TickBatch.trial_id) == trial.id).order_by(col(TickBatch.seq).desc())
    ).first()
    if last is None or last.n_ticks == 0:
        return 0, 0.0
    return last.first_tick + last.n_ticks - 1, last.t_last


def _step_view(
    step: Step,
    steps: list[Step],
    labels: Mapping[str, str],
    settings: Mapping[str, Any],
    describe: DescribeTask | None,
) -> dict[str, Any]:
    label = None if step.system is None else labels[step.system]
    return {
        "key": step.key,
        "kind": step.kind,
        "title": _title(step, steps, label),
        "block": step.block,
        "system": label,
        "task": step.task,
        "trial_kind": step.trial_kind,
        "index": step.index,
        "modes": list(step.modes),
        "instruction": None
        if describe is None or step.task is None
        else describe(step.task, step.scene_options),
        "time_limit_s": settings["trial_time_limit_s"] if step.kind == "trial" else None,
    }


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


def _title(step: Step, steps: list[Step], label: str | None) -> str:
    if step.kind in TITLES:
        return TITLES[step.kind]
    if step.kind == "tutorial":
        return f"{label}: how it works"
    if step.kind == "tlx":
        return f"{label}: how demanding it was"
    if step.kind == "likert":
        return f"{label}: what you think of it"
    of_kind = sum(other.block == step.block and other.trial_kind == step.trial_kind for other in steps)
    what = "practice trial" if step.trial_kind == "practice" else "trial"
    return f"{label}: {what} {step.index} of {of_kind}"
