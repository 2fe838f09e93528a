"""Experimenters' login sessions, kept on the server.

The login cookie holds a random secret (256 bits); the database keeps only its
SHA-256, so a copy of the database opens no session. Each session has its own CSRF
token, an absolute expiry, and ends early when logged out (revoked) or when its account
is disabled.
"""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import dataclass
from datetime import datetime, timedelta

from sqlmodel import Session, col, select

from study.accounts import audit
from study.accounts.experimenters import experimenter_by_name
from study.storage.tables import AdminSession, Experimenter, utc_now
from study.storage.transaction import committed

SECRET_BYTES = 32
"""The cookie's secret and the CSRF token: secrets.token_urlsafe(32), 256 bits each."""
LAST_SEEN_STEP_S = 60.0
"""``last_seen_at`` is written at most this often per session [s]: a page load is a
read, not a write, most of the time (SQLite has one writer)."""


@dataclass(frozen=True)
class Login:
    """A valid session and its account."""

    session: AdminSession
    experimenter: Experimenter


def token_hash(secret: str) -> str:
    """The SHA-256 (hex) a cookie's secret is stored as."""
    return hashlib.sha256(secret.encode()).hexdigest()


def open_login(
    session: Session, experimenter: Experimenter, *, lifetime_s: float, address: str | None
) -> tuple[str, AdminSession]:
    """Start a session for ``experimenter``: committed with its login time and a
    ``login`` audit entry. Returns the cookie's secret, which is stored nowhere, and
    the session."""
    assert experimenter.id is not None, "a login is for a stored account"
    now = utc_now()
    secret = secrets.token_urlsafe(SECRET_BYTES)
    opened = AdminSession(
        experimenter_id=experimenter.id,
        token_hash=token_hash(secret),
        csrf_token=secrets.token_urlsafe(SECRET_BYTES),
        created_at=now,
        expires_at=now + timedelta(seconds=lifetime_s),
        last_seen_at=now,
        address=address,
    )
    with committed(session):
        experimenter.last_login_at = now
        session.add(experimenter)
        session.add(opened)
        audit.record(session, actor=experimenter, action="login", after={"address": address})
    session.refresh(opened)
    return secret, opened


UNKNOWN_NAME = "(no such account)"
"""The actor of a failed login whose name has no account: what was typed is not kept
(it may be a password typed in the wrong field)."""


def record_failed_login(session: Session, name: str, *, address: str | None) -> None:
    """A ``login.failed`` audit entry, committed: the account if the name has one."""
    with committed(session):
        experimenter = experimenter_by_name(session, name)
        audit.record(
            session, actor=experimenter or UNKNOWN_NAME, action="login.failed", after={"address": address}
        )


def login_of(session: Session, secret: str, now: datetime | None = None) -> Login | None:
    """The session whose cookie secret this is, if it is valid at ``now``: not expired,
    not revoked, its account enabled. Else None."""
    now = now or utc_now()
    row = session.exec(
        select(AdminSession, Experimenter)
        .join(Experimenter, col(Experimenter.id) == col(AdminSession.experimenter_id))
        .where(col(AdminSession.token_hash) == token_hash(secret))
    ).first()
    if row is None:
        return None
    opened, experimenter = row
    if opened.revoked_at is not None or opened.expires_at <= now or experimenter.disabled_at is not None:
        return None
    if (now - opened.last_seen_at).total_seconds() >= LAST_SEEN_STEP_S:
        with committed(session):
            opened.last_seen_at = now
            session.add(opened)
        session.refresh(opened)
    return Login(opened, experimenter)


def log_out(session: Session, login: Login) -> None:
    """End the session now, with a ``logout`` audit entry; committed. Ending an ended one
    changes nothing."""
    with committed(session):
        opened = session.get(AdminSession, login.session.id)
        if opened is not None and opened.revoked_at is None:
            opened.revoked_at = utc_now()
            session.add(opened)
            audit.record(session, actor=login.experimenter, action="logout")
