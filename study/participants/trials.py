"""A trial's life on the database: started at the participant's current trial
step, ended once (success, timeout, interrupted, abandoned, invalidated), and
run again after an interruption.

- A practice or recorded trial that ends with success or timeout completes its
  step; any other end leaves the step to run again. A tutorial's free practice
  never completes its step (the participant's "Continue" does).
- A trial cut off (closed tab, dropped network, server restart) is interrupted:
  the step stays, and the next start runs it again as attempt + 1 with a new
  seed, drawn like the first from the study's seed (the participant has seen
  the first start pose; a fresh one from the same start-noise distribution
  keeps the trial a fair draw of its condition). Seeds are a fixed function of
  the study's seed, the participant, the step and the attempt, so a study
  replays exactly.
- A finished practice or recorded trial that an experimenter marks invalid
  (:mod:`study.participants.invalidation`) keeps its log and metrics with the
  outcome "invalidated"; its step is queued to run again, as the next attempt
  with a new seed (:mod:`study.participants.participant_state` says when).
- The first end of a trial wins: its own end and a reaper may race.
- The live session stores the "start" and "timeout" events with its ticks;
  only an interruption's event is written here (no session is left to say it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping
from datetime import datetime
from typing import Any

import sqlalchemy as sa
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session, col, func, select

from study.errors import StudyError
from study.metrics import METRICS_VERSION, TrialMetrics
from study.participants.enrolment import derive_seed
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
from study.protocol.flow import Step
from study.storage.tables import (
    TRIAL_OUTCOMES,
    Participant,
    Study,
    TickBatch,
    Trial,
    TrialEndRequest,
    TrialEvent,
    utc_now,
)
from study.storage.transaction import committed, lock_participant

ENDED_OUTCOMES = tuple(outcome for outcome in TRIAL_OUTCOMES if outcome != "running")
ADVANCING_OUTCOMES = ("success", "timeout")
"""A practice or recorded trial that ends so completes its step; any other end leaves it to run again."""


IDENTITY_SETTING = "system_identity"
"""The key of ``Trial.settings`` that holds what the trial's control system depended on
besides its settings (SCL's weights and their digest), for a replay to check."""
GUIDES_SETTING = "guide_arrows"
"""The key of ``Trial.settings`` that says whether the participant's 3D view drew the
control system's guide arrows (Point and Go's overlays: the way it points, the rotation
goal; the other systems have none). False since they were taken out of study trials, so
that every system's view is the same, as in the paper, where participants saw only the
real gripper; a trial stored without the key (before) drew them: :func:`guides_shown`."""
Identify = Callable[[str, str], Mapping[str, str]]
"""(system, scene) → what that system depends on there (``controllers.system_identity``:
this package does not import the controllers)."""


class TrialError(StudyError):
    """A trial that cannot be started or ended as asked; the message says what can."""


def start_trial(
    session: Session,
    participant: Participant,
    key: str,
    *,
    identify: Identify | None = None,
    instance: str | None = None,
) -> Trial:
    """The trial of the current step ``key`` (a trial step, or a tutorial's free
    practice): the one running (whichever instance runs it), else a new one with the
    next attempt number, run by ``instance`` (the app instance's name, ``Trial.instance``).

    ``Trial.settings`` holds everything a run (and its replay) needs
    (:func:`trial_settings`), and with ``identify``, what the system depends on
    besides them (:data:`IDENTITY_SETTING`; nothing is stored when it says nothing).
    """
    try:
        with committed(session):
            now = lock_participant(session, participant)
            study = study_of(session, participant)
            refuse_if_left(participant, study)
            refuse_if_not_open(participant, study)
            running = running_trial(session, participant)
            step = require_current(current_of(plan_of(study, participant), participant, running), key)
            if step.kind not in ("trial", "tutorial"):
                raise TrialError(
                    f"step {key!r} is a {step.kind} step and has no trial; trials run in trial and"
                    " tutorial steps"
                )
            if running is None:
                return _new_trial(session, study, participant, step, now, identify, instance)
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
    """End a running trial with ``outcome`` (one of :data:`ENDED_OUTCOMES`), its
    ``metrics`` (computed from its stored ticks with the trial's
    ``settings["pause_threshold_s"]``), why (``reason``, for the experimenter)
    and ``ticks``, the number of tick records stored (tick 0, the start, included).

    A trial that has already ended is returned as it is (the first end wins).
    An interruption is stored as an event at the trial's last stored tick.
    """
    if outcome not in ENDED_OUTCOMES:
        raise TrialError(f"outcome: one of {', '.join(ENDED_OUTCOMES)}, got {outcome!r}")
    if ticks is not None and (isinstance(ticks, bool) or not isinstance(ticks, int) or ticks < 0):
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
            end_trial(session, trial, outcome, now, reason=reason, ticks=ticks, metrics=metrics)
            if outcome in ADVANCING_OUTCOMES and trial.kind != "free":
                move_on(participant, participant_plan(session, participant), trial.step_key, now)
                session.add(participant)
    return trial


def interrupt_running(session: Session, reason: str, *, instance: str | None = None) -> int:
    """Mark every running trial interrupted (at a server's start: their sessions died with
    the last server), or with ``instance``, only those that instance ran and those no
    instance runs (at an instance's start: the others' trials are theirs, or, once their
    heartbeat has expired, the other instances' to interrupt); returns how many were.
    Each runs again at its participant's next start."""
    with committed(session):
        now = utc_now()
        query = select(Trial).where(col(Trial.outcome) == "running")
        if instance is not None:
            query = query.where(col(Trial.instance).is_(None) | (col(Trial.instance) == instance))
        running = list(session.exec(query))
        for trial in running:
            end_trial(session, trial, "interrupted", now, reason=reason)
    return len(running)


def ask_end(session: Session, trial_id: int, outcome: str, reason: str, *, asked_by: str) -> bool:
    """Ask the instance that runs trial ``trial_id`` to end it with ``outcome`` (abandoned
    or interrupted) for ``reason``; False when it is not running (nothing is asked). An
    end asked already stays the one asked."""
    with committed(session):
        trial = session.get(Trial, trial_id, with_for_update=True)
        if trial is None or trial.outcome != "running":
            return False
        if session.get(TrialEndRequest, trial_id) is None:
            session.add(TrialEndRequest(trial_id=trial_id, outcome=outcome, reason=reason, asked_by=asked_by))
    return True


def end_requests(session: Session, trial_ids: Collection[int]) -> list[TrialEndRequest]:
    """The ends asked of the trials ``trial_ids`` (an instance's running trials)."""
    if not trial_ids:
        return []
    query = select(TrialEndRequest).where(col(TrialEndRequest.trial_id).in_(list(trial_ids)))
    return list(session.exec(query))


def trial_settings(study_settings: dict[str, Any], participant: Participant, *, free: bool) -> dict[str, Any]:
    """What a trial runs (and replays) with: the ``controllers.ControlSettings``
    fields ``alpha_rad`` [rad], ``linear_speed_m_s`` [m/s] and
    ``angular_speed_rad_s`` [rad/s] (the study's caps times the participant's
    speed scale), ``dead_zone`` (fraction of full deflection), ``speed_scale``,
    ``start_noise``, ``time_limit_s`` [s] (None for a tutorial's free practice),
    ``pause_threshold_s`` [s] and :data:`GUIDES_SETTING` (False: no guide arrows)."""
    return {
        "alpha_rad": math.radians(study_settings["alpha_deg"]),
        "linear_speed_m_s": study_settings["linear_speed_m_s"] * participant.speed_scale,
        "angular_speed_rad_s": study_settings["angular_speed_rad_s"] * participant.speed_scale,
        "dead_zone": participant.dead_zone,
        "speed_scale": participant.speed_scale,
        "start_noise": study_settings["start_noise"],
        "time_limit_s": None if free else study_settings["trial_time_limit_s"],
        "pause_threshold_s": study_settings["pause_threshold_s"],
        GUIDES_SETTING: False,
    }


def guides_shown(settings: Mapping[str, Any]) -> bool:
    """Whether a trial with these ``Trial.settings`` drew the control system's guide arrows
    in its participant's view (:data:`GUIDES_SETTING`; True for a trial stored before the
    key was, which drew them)."""
    return bool(settings.get(GUIDES_SETTING, True))


def end_trial(
    session: Session,
    trial: Trial,
    outcome: str,
    now: datetime,
    *,
    reason: str | None = None,
    ticks: int | None = None,
    metrics: TrialMetrics | None = None,
) -> None:
    """Store the end of a running trial at ``now`` (UTC), in the caller's transaction
    (an end asked of it by another instance is answered so, and deleted)."""
    session.execute(sa.delete(TrialEndRequest).where(col(TrialEndRequest.trial_id) == trial.id))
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
        trial.first_target_entry_s = metrics.first_target_entry_s
        trial.pause_threshold_s = trial.settings.get("pause_threshold_s")
        trial.metrics_version = METRICS_VERSION
    if outcome == "interrupted":
        tick, t = _last_tick(session, trial)
        session.add(
            TrialEvent(
                trial_id=row_id(trial),
                preset_version=trial.preset_version,
                tick=tick,
                t=t,
                kind=outcome,
                detail={} if reason is None else {"reason": reason},
            )
        )
    session.add(trial)
    session.flush()


def _new_trial(
    session: Session,
    study: Study,
    participant: Participant,
    step: Step,
    now: datetime,
    identify: Identify | None,
    instance: str | None,
) -> Trial:
    if step.system is None or step.block is None or step.task is None or step.trial_kind is None:
        raise TrialError(f"step {step.key!r} ({step.kind}) names no system, block, task and kind of trial")
    settings = trial_settings(study.settings, participant, free=step.trial_kind == "free")
    identity = dict(identify(step.system, step.task)) if identify is not None else {}
    if identity:
        settings[IDENTITY_SETTING] = identity
    earlier = session.exec(
        select(func.count()).where(
            col(Trial.participant_id) == participant.id, col(Trial.step_key) == step.key
        )
    ).one()
    attempt = earlier + 1
    trial = Trial(
        participant_id=row_id(participant),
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
        settings=settings,
        started_at=now,
        instance=instance,
    )
    if participant.status == "enrolled":
        participant.status = "active"
    session.add_all([trial, participant])
    session.flush()
    return trial


def _last_tick(session: Session, trial: Trial) -> tuple[int, float]:
    """The index and simulated time [s] of the trial's last stored tick (0, 0.0 if none is)."""
    last = session.exec(
        select(TickBatch).where(col(TickBatch.trial_id) == trial.id).order_by(col(TickBatch.seq).desc())
    ).first()
    if last is None or last.n_ticks == 0:
        return 0, 0.0
    return last.first_tick + last.n_ticks - 1, last.t_last
