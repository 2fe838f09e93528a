"""What every experimenter's action on a study shares: who acted, the error it
raises when it cannot be done, and how moments are written in its audit entry.

Each action is one transaction that writes its change and its audit entry
(:func:`study.accounts.audit.record`, with the values before and after) together:
both are stored, or (on an error) neither.
"""

from __future__ import annotations

from datetime import datetime

import sqlalchemy as sa
from sqlmodel import Session, col, select

from study.errors import StudyError
from study.storage.tables import Experimenter, Participant, Trial

Actor = Experimenter | str
"""Who acts: an experimenter's account, or a name ("cli:alice", "demo-study")."""


class ActionError(StudyError, ValueError):
    """An experimenter's change that cannot be made; the message says what can."""


def iso(moment: datetime | None) -> str | None:
    """A moment for an audit entry's JSON: ISO 8601 (UTC), or None."""
    return None if moment is None else moment.isoformat()


def hold_participant(session: Session, participant: Participant) -> None:
    """Hold the participant's row until the transaction ends and reload it, as
    :func:`study.storage.transaction.lock_participant` does for the flow, but
    without touching ``last_seen_at``: an experimenter's action is not the
    participant being seen."""
    session.execute(
        sa.update(Participant).where(col(Participant.id) == participant.id).values(step=Participant.step),
        execution_options={"synchronize_session": False},
    )
    session.refresh(participant)


def refuse_if_deleted(participant: Participant) -> None:
    """Raise :class:`ActionError` if the participant's data were deleted at their request."""
    if participant.data_deleted_at is not None:
        raise ActionError(
            f"participant {participant.code}'s data were deleted on {iso(participant.data_deleted_at)}: "
            "nothing more can be done for them"
        )


def running_trials_of_study(session: Session, study_id: int) -> list[Trial]:
    """Every trial of the study's participants that is running now."""
    return list(
        session.exec(
            select(Trial)
            .join(Participant, col(Participant.id) == col(Trial.participant_id))
            .where(col(Participant.study_id) == study_id, col(Trial.outcome) == "running")
            .order_by(col(Trial.id))
        )
    )
