"""Experimenter accounts on both databases: made with a valid name and password (and
audited), refused otherwise with nothing stored; a login is checked with one argon2
verification whatever the answer; disabling ends the account's logins."""

import pytest
from sqlmodel import Session, col, func, select

from study.accounts import experimenters, passwords
from study.accounts.errors import AccountError
from study.accounts.experimenters import (
    authenticate,
    create_experimenter,
    disable_experimenter,
    list_experimenters,
)
from study.accounts.login_sessions import login_of, open_login
from study.storage.tables import AuditEntry, Experimenter

PASSWORD = "a long enough password"


def _count(session, table) -> int:
    return session.exec(select(func.count()).select_from(table)).one()


def test_an_account_stores_an_argon2_hash_and_is_audited(engine):
    with Session(engine) as session:
        made = create_experimenter(session, "alice.b-2_x", PASSWORD, actor="cli:root")

        assert made.id is not None
        assert made.password_hash.startswith("$argon2id$")
        assert PASSWORD not in made.password_hash
        assert made.disabled_at is None
        (entry,) = session.exec(select(AuditEntry)).all()
        assert (entry.actor, entry.action, entry.after) == (
            "cli:root",
            "experimenter.create",
            {"name": made.name},
        )


@pytest.mark.parametrize("name", ["", "a b", "ålice", "alice/..", "x" * 65, "alice\n", "<script>"])
def test_a_bad_name_is_refused_saying_what_is_valid_and_nothing_is_stored(engine, name):
    with Session(engine) as session:
        with pytest.raises(AccountError, match="valid: 1 to 64 letters, digits"):
            create_experimenter(session, name, PASSWORD, actor="cli:root")
        assert _count(session, Experimenter) == 0
        assert _count(session, AuditEntry) == 0


def test_a_name_taken_is_refused_and_the_first_account_stays(engine):
    with Session(engine) as session:
        first = create_experimenter(session, "alice", PASSWORD, actor="cli:root")
        with pytest.raises(AccountError, match="already exists"):
            create_experimenter(session, "alice", "another long password", actor="cli:root")
        assert [e.password_hash for e in list_experimenters(session)] == [first.password_hash]
        assert _count(session, AuditEntry) == 1


def test_a_short_password_is_refused_and_nothing_is_stored(engine):
    with Session(engine) as session:
        with pytest.raises(AccountError, match="at least"):
            create_experimenter(session, "alice", "short", actor="cli:root")
        assert _count(session, Experimenter) == 0


def test_authenticate_answers_the_account_only_for_its_own_password(engine):
    with Session(engine) as session:
        made = create_experimenter(session, "alice", PASSWORD, actor="cli:root")

        assert authenticate(session, "alice", PASSWORD).id == made.id
        assert authenticate(session, "alice", PASSWORD + "!") is None
        assert authenticate(session, "Alice", PASSWORD) is None  # names are exact
        assert authenticate(session, "bob", PASSWORD) is None
        assert authenticate(session, "not a name at all", PASSWORD) is None


@pytest.mark.parametrize("case", ["right", "wrong password", "unknown name", "invalid name", "disabled"])
def test_every_login_check_costs_one_argon2_verification(engine, monkeypatch, case):
    """The time taken does not tell whether a name exists or is disabled: each case
    verifies one hash with the same parameters (the dummy hash's are the real ones)."""
    with Session(engine) as session:
        create_experimenter(session, "alice", PASSWORD, actor="cli:root")
        if case == "disabled":
            disable_experimenter(session, "alice", actor="cli:root")
        verified: list[str] = []

        def counting(password, password_hash):
            verified.append(password_hash)
            return passwords.verify_password(password, password_hash)

        monkeypatch.setattr(experimenters, "verify_password", counting)
        name = {"unknown name": "bob", "invalid name": "no such/name"}.get(case, "alice")
        password = PASSWORD + "!" if case == "wrong password" else PASSWORD

        found = authenticate(session, name, password)

        assert (found is not None) == (case == "right")
        assert len(verified) == 1
        assert verified[0].startswith("$argon2id$v=19$m=65536,t=3,p=4$")


def test_disabling_an_account_ends_its_logins_and_is_audited_once(engine):
    with Session(engine) as session:
        made = create_experimenter(session, "alice", PASSWORD, actor="cli:root")
        secret, _ = open_login(session, made, lifetime_s=3600, address="10.0.0.1")
        assert login_of(session, secret) is not None

        disable_experimenter(session, "alice", actor="cli:root")
        disable_experimenter(session, "alice", actor="cli:root")

        assert login_of(session, secret) is None
        assert authenticate(session, "alice", PASSWORD) is None
        actions = session.exec(select(AuditEntry.action).order_by(col(AuditEntry.id))).all()
        assert actions == ["experimenter.create", "login", "experimenter.disable"]


def test_disabling_an_unknown_account_is_refused(engine):
    with Session(engine) as session, pytest.raises(AccountError, match="no experimenter is named 'bob'"):
        disable_experimenter(session, "bob", actor="cli:root")
