"""The audit log: who did what, when, to which study, participant or trial, with the
values before and after. Append-only: the database's triggers refuse to change or
delete an entry (migration 0002), and nothing here tries.

:func:`record` adds an entry to the caller's session without committing, so that the
change and its entry are committed together, or neither is.
"""

from __future__ import annotations

import getpass
from typing import Any

from sqlmodel import Session, col, select

from study.storage.tables import AuditEntry, Experimenter, Participant

DEFAULT_PAGE = 100
"""Entries per page of :func:`entries` unless the caller asks for another count."""


def cli_actor() -> str:
    """The actor of a command-line action: "cli:" and the operating system's user name."""
    try:
        user = getpass.getuser()
    except OSError:  # no user name in the environment nor the password database
        user = "unknown"
    return f"cli:{user}"


def record(
    session: Session,
    *,
    actor: Experimenter | str,
    action: str,
    study_id: int | None = None,
    participant: Participant | None = None,
    trial_id: int | None = None,
    before: dict[str, Any] | None = None,
    after: dict[str, Any] | None = None,
    reason: str | None = None,
) -> AuditEntry:
    """Add an entry for ``action`` (a dotted verb, e.g. ``participant.withdraw``) to
    ``session``, uncommitted. ``actor`` is the acting account, or a name in words for
    the command line ("cli:<user>") and the demo ("demo-study"). A participant gives
    its study too, unless ``study_id`` says it."""
    if not action:
        raise ValueError("an audit entry needs an action (a dotted verb such as study.create)")
    experimenter = actor if isinstance(actor, Experimenter) else None
    entry = AuditEntry(
        experimenter_id=experimenter.id if experimenter is not None else None,
        actor=experimenter.name if experimenter is not None else str(actor),
        action=action,
        study_id=study_id if study_id is not None or participant is None else participant.study_id,
        participant_id=participant.id if participant is not None else None,
        participant_code=participant.code if participant is not None else None,
        trial_id=trial_id,
        before=before,
        after=after,
        reason=reason,
    )
    session.add(entry)
    return entry


def entries(
    session: Session, *, study_id: int | None = None, limit: int = DEFAULT_PAGE, offset: int = 0
) -> list[AuditEntry]:
    """Entries newest first (of one study, or all), ``limit`` of them from ``offset``."""
    query = select(AuditEntry)
    if study_id is not None:
        query = query.where(col(AuditEntry.study_id) == study_id)
    query = query.order_by(col(AuditEntry.id).desc()).offset(offset).limit(limit)
    return list(session.exec(query))
