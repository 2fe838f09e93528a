"""An experimenter's notes on a participant (what happened in a session, why someone
was excluded): kept with the participant, shown on their admin page, deleted with
their data."""

from __future__ import annotations

from sqlmodel import Session, col, select

from study.accounts.audit import record
from study.free_text import check_free_text
from study.participants.actions import ActionError, Actor, hold_participant, refuse_if_deleted
from study.participants.participant_state import row_id
from study.storage.tables import NOTE_TEXT_MAX, Experimenter, Participant, ParticipantNote
from study.storage.transaction import committed


def add_note(session: Session, participant: Participant, text: str, *, actor: Actor) -> ParticipantNote:
    """Add a note of 1 to ``NOTE_TEXT_MAX`` characters (after trimming white space) to
    the participant. Audited as ``participant.note`` with the note's id and length:
    not its text, which goes when their data are deleted, while the audit stays."""
    trimmed = text.strip() if isinstance(text, str) else ""
    if not 1 <= len(trimmed) <= NOTE_TEXT_MAX:
        raise ActionError(f"note: 1 to {NOTE_TEXT_MAX} characters of text, got {len(trimmed)}")
    check_free_text("note", trimmed)
    with committed(session):
        hold_participant(session, participant)
        refuse_if_deleted(participant)
        note = ParticipantNote(
            participant_id=row_id(participant),
            experimenter_id=actor.id if isinstance(actor, Experimenter) else None,
            author=actor.name if isinstance(actor, Experimenter) else actor,
            text=trimmed,
        )
        session.add(note)
        session.flush()
        record(
            session,
            actor=actor,
            action="participant.note",
            study_id=participant.study_id,
            participant=participant,
            after={"note_id": note.id, "characters": len(trimmed)},
        )
    return note


def notes_of(session: Session, participant: Participant) -> list[ParticipantNote]:
    """The participant's notes, oldest first."""
    return list(
        session.exec(
            select(ParticipantNote)
            .where(col(ParticipantNote.participant_id) == participant.id)
            .order_by(col(ParticipantNote.id))
        )
    )
