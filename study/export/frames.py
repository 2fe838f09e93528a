"""A study's data as pandas frames: participants, trials, NASA-TLX, Likert ratings and
rankings, with the codebook's columns (the experimenter's view: real system names).

Questionnaires: one row per participant, task and system (a Likert item: per item
too). Should a participant have answered one twice for the same task and system
(a block run again), the row holds the latest answers (by submission time, then
by the order stored) and ``responses`` says how many there were; the earlier ones
stay in the database. Ticks are never a frame: :mod:`study.export.ticks` streams them.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import Any

import pandas as pd
from sqlmodel import Session, col, func, select

from study.analysis.counting import counts, eligible
from study.export.codebook import IDENTITY_KEYS, JOINED
from study.export.csv_files import frame_of
from study.export.errors import ExportError
from study.participants.enrolment import EnrolmentError, study_by_id
from study.participants.overview import Progress, progress_of
from study.participants.trials import IDENTITY_SETTING, guides_shown
from study.protocol.flow import system_labels
from study.protocol.presets import MODE_NAMES
from study.protocol.questionnaires import LIKERT_ITEMS, TLX_SUBSCALES, raw_tlx
from study.storage.tables import Participant, Ranking, Response, Study, TickBatch, Trial, TrialEvent

FRAMES = ("participants", "trials", "tlx", "likert", "rankings")
"""The frames' names; each is written as ``<name>.csv``."""


def study_for_export(session: Session, study_id: int) -> Study:
    """The study with ``study_id``; the error lists the studies there are."""
    try:
        return study_by_id(session, study_id)
    except EnrolmentError as error:
        raise ExportError(str(error)) from None


def frames(session: Session, study_id: int) -> dict[str, pd.DataFrame]:
    """Every frame of the study ``study_id`` (:data:`FRAMES`), read in one go."""
    study = study_for_export(session, study_id)
    participants = list(
        session.exec(
            select(Participant).where(col(Participant.study_id) == study.id).order_by(col(Participant.id))
        )
    )
    by_id = {participant.id: participant for participant in participants}
    progress = {row.participant.id: row for row in progress_of(session, study)}
    participant_frame = frame_of(
        "participants.csv", [_participant_row(progress[p.id], p) for p in participants]
    )
    trials = frame_of("trials.csv", _trial_rows(session, by_id))
    trials["counts"] = counts(trials, eligible(participant_frame)[0]).astype("boolean")
    return {
        "participants": participant_frame,
        "trials": trials,
        "tlx": frame_of("tlx.csv", _tlx_rows(_latest(session, by_id, "tlx"))),
        "likert": frame_of("likert.csv", _likert_rows(_latest(session, by_id, "likert"))),
        "rankings": frame_of("rankings.csv", _ranking_rows(session, by_id)),
    }


def _joined(values: Iterable[str]) -> str:
    return JOINED.join(values)


def _json(value: Any) -> str | None:
    return None if value is None else json.dumps(value, sort_keys=True, ensure_ascii=False)


def _participant_row(progress: Progress, participant: Participant) -> dict[str, Any]:
    return {
        "participant": participant.code,
        "status": participant.status,
        "slot": participant.slot,
        "system_order": _joined(participant.system_order),
        "task_order": _joined(participant.task_order),
        "age": participant.age,
        "gender": participant.gender,
        "handedness": participant.handedness,
        "robot_experience": participant.robot_experience,
        "joystick_experience": participant.joystick_experience,
        "dead_zone": participant.dead_zone,
        "speed_scale": participant.speed_scale,
        "mapping": _json(participant.mapping),
        "created_at": participant.created_at,
        "consented_at": participant.consented_at,
        "last_seen_at": participant.last_seen_at,
        "finished_at": participant.finished_at,
        "data_deleted_at": participant.data_deleted_at,
        "step": progress.number,
        "steps": progress.total,
        "step_key": progress.step.key,
        "redo_steps": _joined(participant.redo_steps) or None,
        "preset_version": participant.preset_version,
    }


def _label(participant: Participant, system: str | None) -> str | None:
    return None if system is None else system_labels(participant.system_order).get(system)


def _trial_rows(session: Session, participants: dict[int | None, Participant]) -> list[dict[str, Any]]:
    trials = list(
        session.exec(
            select(Trial).where(col(Trial.participant_id).in_(list(participants))).order_by(col(Trial.id))
        )
    )
    logged: dict[int | None, int] = dict(
        session.exec(
            select(TickBatch.trial_id, func.sum(TickBatch.n_ticks))
            .where(col(TickBatch.trial_id).in_([trial.id for trial in trials]))
            .group_by(col(TickBatch.trial_id))
        ).all()
    )
    views: dict[int | None, list[str]] = {}
    for trial_id, t, detail in session.exec(
        select(TrialEvent.trial_id, TrialEvent.t, TrialEvent.detail)
        .where(col(TrialEvent.trial_id).in_([trial.id for trial in trials]), col(TrialEvent.kind) == "view")
        .order_by(col(TrialEvent.trial_id), col(TrialEvent.tick), col(TrialEvent.id))
    ).all():
        views.setdefault(trial_id, []).append(f"{detail.get('layout')}@{t:.2f}")
    shown_events = select(TrialEvent).where(
        col(TrialEvent.trial_id).in_([trial.id for trial in trials]), col(TrialEvent.kind) == "view_shown"
    )
    shown: dict[int | None, dict[str, Any]] = {
        event.trial_id: event.detail for event in session.exec(shown_events)
    }
    slowed: dict[int | None, float] = {}
    for trial_id, detail in session.exec(
        select(TrialEvent.trial_id, TrialEvent.detail).where(
            col(TrialEvent.trial_id).in_([trial.id for trial in trials]), col(TrialEvent.kind) == "slowed"
        )
    ).all():
        slowed[trial_id] = slowed.get(trial_id, 0.0) + float(detail.get("given_up_s", 0.0))
    order = {participant_id: number for number, participant_id in enumerate(participants)}
    trials.sort(key=lambda trial: (order[trial.participant_id], trial.id))
    return [
        _trial_row(
            trial,
            participants[trial.participant_id],
            logged.get(trial.id, 0),
            views.get(trial.id, []),
            shown.get(trial.id, {}),
            round(slowed.get(trial.id, 0.0), 3),
        )
        for trial in trials
    ]


def _trial_row(
    trial: Trial,
    participant: Participant,
    ticks_logged: int,
    views: list[str],
    shown: dict[str, Any],
    slowed_s: float,
) -> dict[str, Any]:
    """``shown``: the detail of the trial's view_shown event ({} if it has none)."""
    settings = trial.settings
    identity = settings.get(IDENTITY_SETTING, {})
    time_in_mode = trial.time_in_mode_s
    pause_threshold = trial.pause_threshold_s
    return {
        "trial_id": trial.id,
        "participant": participant.code,
        "block": trial.block,
        "system": trial.system,
        "system_label": _label(participant, trial.system),
        "task": trial.task,
        "kind": trial.kind,
        "index": trial.index,
        "attempt": trial.attempt,
        "step_key": trial.step_key,
        "seed": trial.seed,
        "scene_options": _json(trial.scene_options),
        "modes": _joined(trial.modes),
        "outcome": trial.outcome,
        "outcome_reason": trial.outcome_reason,
        "counts": None,  # set from the whole frame: study.analysis.counting
        "started_at": trial.started_at,
        "ended_at": trial.ended_at,
        "view_wait_s": shown.get("wait_s"),
        "clock_started_by": shown.get("by"),
        "slowed_s": slowed_s,
        "completion_time_s": trial.completion_time_s,
        "mode_switches": trial.mode_switches,
        "pauses": trial.pauses,
        "pause_threshold_s": settings.get("pause_threshold_s")
        if pause_threshold is None
        else pause_threshold,
        "metrics_version": trial.metrics_version,
        "path_length_m": trial.path_length_m,
        "first_target_entry_s": trial.first_target_entry_s,
        **{
            f"time_in_{mode}_s": None if time_in_mode is None else time_in_mode.get(mode, 0.0)
            for mode in MODE_NAMES
        },
        "ticks": trial.ticks,
        "ticks_logged": int(ticks_logged),
        "views": _joined(views) or None,
        "alpha_rad": settings.get("alpha_rad"),
        "linear_speed_m_s": settings.get("linear_speed_m_s"),
        "angular_speed_rad_s": settings.get("angular_speed_rad_s"),
        "dead_zone": settings.get("dead_zone"),
        "speed_scale": settings.get("speed_scale"),
        "start_noise": settings.get("start_noise"),
        "time_limit_s": settings.get("time_limit_s"),
        "guide_arrows": guides_shown(settings),
        **{key: identity.get(key) for key in IDENTITY_KEYS},
        "preset_version": trial.preset_version,
    }


def _latest(
    session: Session, participants: dict[int | None, Participant], instrument: str
) -> list[tuple[Response, Participant, int]]:
    """The latest response of ``instrument`` per participant, task and system, with
    the participant and how many responses there were for that cell."""
    responses = session.exec(
        select(Response)
        .where(col(Response.participant_id).in_(list(participants)), col(Response.instrument) == instrument)
        .order_by(col(Response.submitted_at), col(Response.id))
    )
    cells: dict[tuple[int, str | None, str | None], list[Response]] = {}
    for response in responses:
        cells.setdefault((response.participant_id, response.task, response.system), []).append(response)
    order = {participant_id: number for number, participant_id in enumerate(participants)}
    latest = [(found[-1], participants[key[0]], len(found)) for key, found in cells.items()]
    latest.sort(key=lambda entry: (order[entry[1].id], entry[0].block or 0, entry[0].id or 0))
    return latest


def _questionnaire_keys(response: Response, participant: Participant) -> dict[str, Any]:
    return {
        "participant": participant.code,
        "block": response.block,
        "task": response.task,
        "system": response.system,
        "system_label": _label(participant, response.system),
    }


def _stamp(response: Response | Ranking, responses: int | None = None) -> dict[str, Any]:
    counted = {} if responses is None else {"responses": responses}
    return counted | {
        "step_key": response.step_key,
        "submitted_at": response.submitted_at,
        "preset_version": response.preset_version,
    }


def _tlx_rows(latest: list[tuple[Response, Participant, int]]) -> list[dict[str, Any]]:
    return [
        _questionnaire_keys(response, participant)
        | {subscale.key: response.answers[subscale.key] for subscale in TLX_SUBSCALES}
        | {"raw_tlx": raw_tlx(response.answers)}
        | _stamp(response, count)
        for response, participant, count in latest
    ]


def _likert_rows(latest: list[tuple[Response, Participant, int]]) -> list[dict[str, Any]]:
    return [
        _questionnaire_keys(response, participant)
        | {"item": item.key, "rating": response.answers[item.key]}
        | _stamp(response, count)
        for response, participant, count in latest
        for item in LIKERT_ITEMS
    ]


def _ranking_rows(session: Session, participants: dict[int | None, Participant]) -> list[dict[str, Any]]:
    rankings = session.exec(
        select(Ranking).where(col(Ranking.participant_id).in_(list(participants))).order_by(col(Ranking.id))
    )
    order = {participant_id: number for number, participant_id in enumerate(participants)}
    rows = sorted(rankings, key=lambda ranking: (order[ranking.participant_id], ranking.id))
    return [
        {
            "participant": participants[ranking.participant_id].code,
            "kind": ranking.kind,
            "rank": rank,
            "system": system,
            "system_label": _label(participants[ranking.participant_id], system),
        }
        | _stamp(ranking)
        for ranking in rows
        for rank, system in enumerate(ranking.systems, start=1)
    ]
