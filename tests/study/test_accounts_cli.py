"""`pointandgo admin create-user | list-users | disable-user | enable-user` on both databases: the
password asked twice or read from standard input, refused in one line when too short
or when the two differ, and every change audited as the command line's user."""

import pytest
from sqlmodel import Session, select
from typer.testing import CliRunner

from server.cli import app
from study.accounts.experimenters import authenticate
from study.accounts.passwords import MIN_PASSWORD_LENGTH
from study.storage.tables import AuditEntry, Experimenter
from tests.server.admin import cheap_password_hashing


@pytest.fixture(autouse=True)
def _cheap_passwords(monkeypatch):
    """Cheap argon2: these tests are about sessions, the audit and the CLI, not hashing."""
    yield from cheap_password_hashing(monkeypatch)


runner = CliRunner()
PASSWORD = "a long enough password"


@pytest.fixture
def invoke(database_url):
    def run(*args, input=None):
        return runner.invoke(
            app, ["admin", *args], input=input, env={"POINTANDGO_DATABASE_URL": database_url}
        )

    return run


def _accounts(engine):
    with Session(engine) as session:
        return session.exec(select(Experimenter)).all()


def test_create_user_asks_the_password_twice_and_stores_its_hash(invoke, engine):
    result = invoke("create-user", "alice", input=f"{PASSWORD}\n{PASSWORD}\n")

    assert result.exit_code == 0, result.output
    assert "experimenter alice created" in result.stdout
    assert PASSWORD not in result.output  # hidden input is not echoed
    with Session(engine) as session:
        assert authenticate(session, "alice", PASSWORD) is not None
        (entry,) = session.exec(select(AuditEntry)).all()
        assert entry.action == "experimenter.create"
        assert entry.actor.startswith("cli:")


def test_create_user_reads_the_password_from_standard_input(invoke, engine):
    result = invoke("create-user", "alice", "--password-stdin", input=f"{PASSWORD}\n")

    assert result.exit_code == 0, result.output
    with Session(engine) as session:
        assert authenticate(session, "alice", PASSWORD) is not None


def test_two_different_passwords_are_asked_again(invoke, engine):
    result = invoke("create-user", "alice", input=f"{PASSWORD}\n{PASSWORD}x\n{PASSWORD}\n{PASSWORD}\n")

    assert result.exit_code == 0, result.output
    assert "do not match" in result.output.lower()
    with Session(engine) as session:
        assert authenticate(session, "alice", PASSWORD) is not None


@pytest.mark.parametrize("stdin", [True, False])
def test_a_short_password_is_refused_in_one_line_and_nothing_is_stored(invoke, engine, stdin):
    short = "x" * (MIN_PASSWORD_LENGTH - 1)
    args = ("create-user", "alice", "--password-stdin") if stdin else ("create-user", "alice")
    result = invoke(*args, input=f"{short}\n" if stdin else f"{short}\n{short}\n")

    assert result.exit_code == 2
    assert result.stderr.strip() == (
        f"error: the password has {len(short)} characters; valid: at least {MIN_PASSWORD_LENGTH} characters"
    )
    assert _accounts(engine) == []


def test_one_character_is_said_as_one():
    from study.accounts.errors import AccountError
    from study.accounts.passwords import check_password

    with pytest.raises(AccountError, match="has 1 character;"):
        check_password("x")


def test_a_bad_name_is_refused_before_the_password_is_asked(invoke, engine):
    result = invoke("create-user", "bad name!", "--password-stdin", input="x\n")

    assert result.exit_code == 2
    assert result.stderr.startswith("error: not an experimenter name: 'bad name!'; valid:")
    assert _accounts(engine) == []


def test_a_bad_or_taken_name_is_refused_in_one_line(invoke, engine):
    bad = invoke("create-user", "a b", "--password-stdin", input=f"{PASSWORD}\n")
    assert bad.exit_code == 2
    assert bad.stderr.startswith("error: not an experimenter name: 'a b'; valid:")

    assert invoke("create-user", "alice", "--password-stdin", input=f"{PASSWORD}\n").exit_code == 0
    taken = invoke("create-user", "alice", "--password-stdin", input=f"{PASSWORD}\n")
    assert taken.exit_code == 2
    assert taken.stderr.strip() == "error: an experimenter named 'alice' already exists"
    assert len(_accounts(engine)) == 1


def test_list_and_disable_users(invoke, engine):
    for name in ("bob", "alice"):
        assert invoke("create-user", name, "--password-stdin", input=f"{PASSWORD}\n").exit_code == 0

    disabled = invoke("disable-user", "bob")
    listed = invoke("list-users")

    assert disabled.exit_code == 0, disabled.output
    lines = listed.stdout.splitlines()
    assert [line.split("\t")[:2] for line in lines] == [["alice", "enabled"], ["bob", "disabled"]]
    assert "last login never" in lines[0]
    assert invoke("disable-user", "carol").exit_code == 2


def test_enable_user_lets_a_disabled_account_log_in_again_and_is_audited(invoke, engine):
    assert invoke("create-user", "bob", "--password-stdin", input=f"{PASSWORD}\n").exit_code == 0
    assert invoke("disable-user", "bob").exit_code == 0
    with Session(engine) as session:
        assert authenticate(session, "bob", PASSWORD) is None

    enabled = invoke("enable-user", "bob")
    again = invoke("enable-user", "bob")  # enabled already: nothing changes, nothing audited

    assert enabled.exit_code == 0, enabled.output
    assert "experimenter bob enabled" in enabled.stdout
    assert again.exit_code == 0, again.output
    assert invoke("list-users").stdout.split("\t")[:2] == ["bob", "enabled"]
    with Session(engine) as session:
        assert authenticate(session, "bob", PASSWORD) is not None
        entries = session.exec(select(AuditEntry).order_by(AuditEntry.id)).all()
    assert [e.action for e in entries] == [
        "experimenter.create",
        "experimenter.disable",
        "experimenter.enable",
    ]
    assert entries[-1].actor.startswith("cli:")
    assert (entries[-1].before["disabled"], entries[-1].after["disabled"]) == (True, False)
    unknown = invoke("enable-user", "carol")
    assert unknown.exit_code == 2
    assert unknown.stderr.strip() == "error: no experimenter is named 'carol'"


def test_set_password_replaces_the_password_and_ends_the_open_logins(invoke, engine):
    from study.accounts.login_sessions import login_of, open_login

    assert invoke("create-user", "alice", "--password-stdin", input=f"{PASSWORD}\n").exit_code == 0
    with Session(engine) as session:
        secret, _ = open_login(
            session, authenticate(session, "alice", PASSWORD), lifetime_s=3600, address=None
        )

    result = invoke("set-password", "alice", input="another long password\nanother long password\n")

    assert result.exit_code == 0, result.output
    with Session(engine) as session:
        assert authenticate(session, "alice", PASSWORD) is None
        assert authenticate(session, "alice", "another long password") is not None
        assert login_of(session, secret) is None
        actions = session.exec(select(AuditEntry.action).order_by(AuditEntry.id)).all()
        assert actions[-1] == "experimenter.password"
    assert invoke("set-password", "bob", "--password-stdin", input=f"{PASSWORD}\n").exit_code == 2
