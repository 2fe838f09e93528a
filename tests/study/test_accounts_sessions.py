"""Login sessions on both databases: the cookie's secret is stored only as its SHA-256;
a session is valid until it expires, is logged out, or its account is disabled."""

import hashlib
from datetime import timedelta

import pytest
from sqlmodel import Session, select

from study.accounts.experimenters import create_experimenter
from study.accounts.login_sessions import LAST_SEEN_STEP_S, log_out, login_of, open_login
from study.storage.tables import AdminSession, AuditEntry
from tests.server.admin import cheap_password_hashing


@pytest.fixture(autouse=True)
def _cheap_passwords(monkeypatch):
    """Cheap argon2: these tests are about sessions, the audit and the CLI, not hashing."""
    yield from cheap_password_hashing(monkeypatch)


LIFETIME_S = 12 * 3600


def _alice(session):
    return create_experimenter(session, "alice", "a long enough password", actor="cli:root")


def test_a_session_keeps_the_sha256_of_its_secret_and_a_csrf_token_of_its_own(engine):
    with Session(engine) as session:
        alice = _alice(session)
        secret, opened = open_login(session, alice, lifetime_s=LIFETIME_S, address="10.0.0.1")
        other_secret, other = open_login(session, alice, lifetime_s=LIFETIME_S, address=None)

        assert opened.token_hash == hashlib.sha256(secret.encode()).hexdigest()
        assert len(secret) >= 43  # 256 bits in URL-safe base64
        assert secret != other_secret
        assert opened.csrf_token != other.csrf_token
        assert opened.expires_at - opened.created_at == timedelta(seconds=LIFETIME_S)
        stored = session.exec(select(AdminSession)).all()
        assert all(secret not in (row.token_hash, row.csrf_token) for row in stored)
        assert alice.last_login_at == other.created_at


def test_a_session_opens_until_its_expiry_and_not_from_then(engine):
    with Session(engine) as session:
        alice = _alice(session)
        secret, opened = open_login(session, alice, lifetime_s=LIFETIME_S, address=None)

        just_before = opened.expires_at - timedelta(milliseconds=1)
        assert login_of(session, secret, now=just_before).experimenter.id == alice.id
        assert login_of(session, secret, now=opened.expires_at) is None


def test_an_unknown_or_altered_secret_opens_nothing(engine):
    with Session(engine) as session:
        alice = _alice(session)
        secret, opened = open_login(session, alice, lifetime_s=LIFETIME_S, address=None)

        assert login_of(session, secret[:-1] + ("A" if secret[-1] != "A" else "B")) is None
        assert login_of(session, opened.token_hash) is None  # the stored hash is no cookie
        assert login_of(session, "") is None


def test_logging_out_ends_the_session_once_and_is_audited(engine):
    with Session(engine) as session:
        alice = _alice(session)
        secret, _ = open_login(session, alice, lifetime_s=LIFETIME_S, address=None)
        login = login_of(session, secret)

        log_out(session, login)
        log_out(session, login)

        assert login_of(session, secret) is None
        actions = [entry.action for entry in session.exec(select(AuditEntry))]
        assert actions == ["experimenter.create", "login", "logout"]


def test_last_seen_is_written_at_most_once_a_step(engine):
    with Session(engine) as session:
        alice = _alice(session)
        secret, opened = open_login(session, alice, lifetime_s=LIFETIME_S, address=None)
        start = opened.last_seen_at

        soon = login_of(session, secret, now=start + timedelta(seconds=LAST_SEEN_STEP_S / 2))
        assert soon.session.last_seen_at == start
        later = start + timedelta(seconds=LAST_SEEN_STEP_S)
        assert login_of(session, secret, now=later).session.last_seen_at == later
