"""Deleting a participant's data at their request: their trials (with the tick logs
and events), questionnaire answers, rankings, the notes on them and their answers
about themselves.

The participant's row stays, withdrawn (or excluded, if they were), with
``data_deleted_at`` set: its slot stays counted as held by someone who left, so the
Latin square's bookkeeping (:func:`study.participants.enrolment.free_slots`) is
unchanged, and their code is not handed out again. Their link changes nothing
any more. The audit entry says how many rows went, never what they held.
"""

from __future__ import annotations

from typing import Any

import sqlalchemy as sa
from sqlmodel import Session, col, func, select

from study.accounts.audit import record
from study.free_text import check_free_text
from study.participants.actions import ActionError, Actor, hold_participant, iso, refuse_if_deleted
from study.participants.enrolment import LEFT_STATUSES
from study.participants.participant_state import running_trial
from study.protocol.questionnaires import DEMOGRAPHICS
from study.storage.tables import (
    Participant,
    ParticipantNote,
    Ranking,
    Response,
    TickBatch,
    Trial,
    TrialEvent,
    utc_now,
)
from study.storage.transaction import committed

DEMOGRAPHIC_FIELDS = tuple(question.key for question in DEMOGRAPHICS)
"""The participant's answers about themselves, kept on their row (the about-you step)."""


def delete_data(
    session: Session, participant: Participant, *, actor: Actor, reason: str | None = None
) -> dict[str, int]:
    """Delete the participant's data (see the module) and mark them withdrawn; returns
    how many of each were deleted. Refused while a trial of theirs is running (stop
    it first: the admin page does, through the trial runner, so that no tick batch
    arrives for a trial that is gone), and for data deleted already. Audited as
    ``participant.delete_data`` with the counts and the status before and after."""
    check_free_text("reason", reason)
    with committed(session):
        hold_participant(session, participant)
        refuse_if_deleted(participant)
        running = running_trial(session, participant)
        if running is not None:
            raise ActionError(
                f"trial {running.id} of participant {participant.code} is running: stop it first, "
                "then delete their data"
            )
        counts = _delete_rows(session, participant)
        counts["answers_about_themselves"] = sum(
            getattr(participant, field) is not None for field in DEMOGRAPHIC_FIELDS
        )
        before = {"status": participant.status, "data_deleted_at": None}
        for field in DEMOGRAPHIC_FIELDS:
            setattr(participant, field, None)
        if participant.status not in LEFT_STATUSES:
            participant.status = "withdrawn"
        participant.redo_steps = []
        participant.data_deleted_at = utc_now()
        session.add(participant)
        after: dict[str, Any] = {
            "status": participant.status,
            "data_deleted_at": iso(participant.data_deleted_at),
            "deleted": counts,
        }
        record(
            session,
            actor=actor,
            action="participant.delete_data",
            study_id=participant.study_id,
            participant=participant,
            before=before,
            after=after,
            reason=reason,
        )
    return counts


def _delete_rows(session: Session, participant: Participant) -> dict[str, int]:
    trial_ids = select(Trial.id).where(col(Trial.participant_id) == participant.id)
    children: list[tuple[str, Any, Any]] = [
        ("tick_batches", TickBatch, col(TickBatch.trial_id).in_(trial_ids)),
        ("trial_events", TrialEvent, col(TrialEvent.trial_id).in_(trial_ids)),
        ("trials", Trial, col(Trial.participant_id) == participant.id),
        ("responses", Response, col(Response.participant_id) == participant.id),
        ("rankings", Ranking, col(Ranking.participant_id) == participant.id),
        ("notes", ParticipantNote, col(ParticipantNote.participant_id) == participant.id),
    ]
    counts = {}
    for name, table, where in children:
        counts[name] = session.exec(select(func.count()).select_from(table).where(where)).one()
        session.execute(sa.delete(table).where(where), execution_options={"synchronize_session": False})
    session.expire_all()
    session.refresh(participant)
    return counts
