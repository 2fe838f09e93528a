"""One transaction per write, and the row locks that make concurrent writers of one
participant (or one study's enrolment) take turns on SQLite and PostgreSQL alike."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime

import sqlalchemy as sa
from sqlmodel import Session, col

from study.storage.tables import Participant, Study, utc_now


@contextmanager
def committed(session: Session) -> Iterator[None]:
    """One transaction: committed when the block ends, rolled back (nothing stored)
    when it raises."""
    try:
        yield
        session.commit()
    except BaseException:
        session.rollback()
        raise


def lock_participant(session: Session, participant: Participant) -> datetime:
    """Hold the participant's row until the transaction ends and reload it; returns now (UTC).

    Make it the transaction's first statement: the UPDATE (of ``last_seen_at``)
    takes the row lock on PostgreSQL and the database's write lock on SQLite, so
    concurrent writers of one participant take turns, and each reads what the
    one before it committed.
    """
    now = utc_now()
    session.execute(
        sa.update(Participant).where(col(Participant.id) == participant.id).values(last_seen_at=now),
        execution_options={"synchronize_session": False},
    )
    session.refresh(participant)
    return now


def lock_study(session: Session, study: Study) -> None:
    """Hold the study's row for this transaction (two enrolments at once take turns) and reload it."""
    session.execute(sa.update(Study).where(col(Study.id) == study.id).values(next_slot=Study.next_slot))
    session.refresh(study)
