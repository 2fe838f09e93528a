"""Experimenter accounts: made, disabled and enabled again from the command line,
checked at login.

A name is 1 to 64 of ``[A-Za-z0-9._-]``, compared exactly (case counts). Checking a
login costs one argon2 verification whatever the answer (an unknown name is checked
against a dummy hash, a disabled account against its own), so the time taken does not
tell which names exist.
"""

from __future__ import annotations

import re

import sqlalchemy as sa
from sqlmodel import Session, col, select

from study.accounts import audit
from study.accounts.errors import AccountError
from study.accounts.passwords import dummy_hash, hash_password, verify_password
from study.storage.tables import EXPERIMENTER_NAME_MAX, AdminSession, Experimenter, utc_now
from study.storage.transaction import committed

NAME_PATTERN = re.compile(rf"[A-Za-z0-9._-]{{1,{EXPERIMENTER_NAME_MAX}}}")
VALID_NAMES = f"1 to {EXPERIMENTER_NAME_MAX} letters, digits, '.', '_' or '-'"


def check_name(name: str) -> None:
    if NAME_PATTERN.fullmatch(name) is None:
        raise AccountError(f"not an experimenter name: {name[:80]!r}; valid: {VALID_NAMES}")


def experimenter_by_name(session: Session, name: str) -> Experimenter | None:
    return session.exec(select(Experimenter).where(col(Experimenter.name) == name)).first()


def create_experimenter(session: Session, name: str, password: str, *, actor: str) -> Experimenter:
    """A new, enabled account, audited as ``actor`` (e.g. "cli:root"); committed.
    Refuses a bad or taken name and a bad password."""
    check_name(name)
    password_hash = hash_password(password)
    experimenter = Experimenter(name=name, password_hash=password_hash)
    try:
        with committed(session):
            session.add(experimenter)
            session.flush()
            audit.record(session, actor=actor, action="experimenter.create", after={"name": name})
    except sa.exc.IntegrityError:
        raise AccountError(f"an experimenter named {name!r} already exists") from None
    session.refresh(experimenter)
    return experimenter


def disable_experimenter(session: Session, name: str, *, actor: str) -> Experimenter:
    """Disable an account, audited as ``actor``; committed. It cannot log in, and its
    open sessions end. Disabling a disabled account changes nothing."""
    return _set_disabled(session, name, disabled=True, actor=actor)


def enable_experimenter(session: Session, name: str, *, actor: str) -> Experimenter:
    """Enable a disabled account again, audited as ``actor``; committed. It can log in
    with its password (the logins it had stay ended: disabling ended them). Enabling an
    enabled account changes nothing."""
    return _set_disabled(session, name, disabled=False, actor=actor)


def _set_disabled(session: Session, name: str, *, disabled: bool, actor: str) -> Experimenter:
    """Disable or enable the account ``name`` with its audit entry (experimenter.disable
    or .enable) in one transaction; nothing when it already is so."""
    with committed(session):
        experimenter = experimenter_by_name(session, name)
        if experimenter is None:
            raise AccountError(f"no experimenter is named {name[:80]!r}")
        if (experimenter.disabled_at is not None) != disabled:
            experimenter.disabled_at = utc_now() if disabled else None
            session.add(experimenter)
            if disabled:
                _end_logins(session, experimenter)
            audit.record(
                session,
                actor=actor,
                action="experimenter.disable" if disabled else "experimenter.enable",
                before={"name": name, "disabled": not disabled},
                after={"name": name, "disabled": disabled},
            )
    session.refresh(experimenter)
    return experimenter


def set_password(session: Session, name: str, password: str, *, actor: str) -> Experimenter:
    """Give an account a new password, audited as ``actor``; committed. Its open logins
    end (whoever knew the old password is logged out)."""
    password_hash = hash_password(password)
    with committed(session):
        experimenter = experimenter_by_name(session, name)
        if experimenter is None:
            raise AccountError(f"no experimenter is named {name[:80]!r}")
        experimenter.password_hash = password_hash
        session.add(experimenter)
        _end_logins(session, experimenter)
        audit.record(session, actor=actor, action="experimenter.password", after={"name": name})
    session.refresh(experimenter)
    return experimenter


def _end_logins(session: Session, experimenter: Experimenter) -> None:
    session.execute(
        sa.update(AdminSession)
        .where(col(AdminSession.experimenter_id) == experimenter.id, col(AdminSession.revoked_at).is_(None))
        .values(revoked_at=utc_now())
    )


def list_experimenters(session: Session) -> list[Experimenter]:
    return list(session.exec(select(Experimenter).order_by(col(Experimenter.name))))


def authenticate(session: Session, name: str, password: str) -> Experimenter | None:
    """The enabled account ``name`` whose password this is, else None; one argon2
    verification in every case. Stores nothing."""
    experimenter = experimenter_by_name(session, name) if NAME_PATTERN.fullmatch(name) else None
    stored = experimenter.password_hash if experimenter is not None else dummy_hash()
    matches = verify_password(password, stored)
    if experimenter is None or experimenter.disabled_at is not None or not matches:
        return None
    return experimenter
