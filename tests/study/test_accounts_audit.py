"""The audit log on both databases: an entry rides in its caller's transaction (both
committed or neither), pages come newest first, and the database itself refuses to
change or delete an entry (the triggers of migration 0002), whatever the client."""

import pytest
import sqlalchemy as sa
from sqlmodel import Session, col, select

from study.accounts.audit import cli_actor, entries, record
from study.accounts.experimenters import create_experimenter
from study.storage.tables import AuditEntry, Participant, Study
from tests.server.admin import cheap_password_hashing


@pytest.fixture(autouse=True)
def _cheap_passwords(monkeypatch):
    """Cheap argon2: these tests are about sessions, the audit and the CLI, not hashing."""
    yield from cheap_password_hashing(monkeypatch)


APPEND_ONLY = "append-only"


def _study(session) -> Study:
    study = Study(name="pilot", preset="p", preset_version="1", protocol={}, settings={}, seed=1)
    session.add(study)
    session.commit()
    session.refresh(study)
    return study


def _participant(session, study) -> Participant:
    made = Participant(
        study_id=study.id, preset_version="1", code="P01", token="t", slot=0, system_order=[], task_order=[]
    )
    session.add(made)
    session.commit()
    session.refresh(made)
    return made


def test_an_entry_is_stored_with_its_transaction_and_not_without(engine):
    with Session(engine) as session:
        study = _study(session)
        participant = _participant(session, study)

        record(session, actor="cli:root", action="participant.note", participant=participant)
        session.rollback()
        assert session.exec(select(AuditEntry)).all() == []

        participant.status = "withdrawn"
        session.add(participant)
        record(
            session,
            actor="cli:root",
            action="participant.withdraw",
            participant=participant,
            before={"status": "active"},
            after={"status": "withdrawn"},
            reason="asked to stop",
        )
        session.commit()

        (entry,) = session.exec(select(AuditEntry)).all()
        assert (entry.study_id, entry.participant_id, entry.participant_code) == (
            study.id,
            participant.id,
            "P01",
        )
        assert (entry.before, entry.after, entry.reason) == (
            {"status": "active"},
            {"status": "withdrawn"},
            "asked to stop",
        )
        assert entry.experimenter_id is None
        assert entry.at.tzinfo is not None


def test_an_experimenter_actor_is_kept_by_id_and_by_name(engine):
    with Session(engine) as session:
        alice = create_experimenter(session, "alice", "a long enough password", actor="cli:root")
        record(session, actor=alice, action="study.create")
        session.commit()

        entry = entries(session, limit=1)[0]
        assert (entry.experimenter_id, entry.actor, entry.action) == (alice.id, "alice", "study.create")


def test_entries_come_newest_first_by_study_in_pages(engine):
    with Session(engine) as session:
        first, second = _study(session), _study(session)
        for n in range(5):
            record(
                session, actor="cli:root", action=f"step.{n}", study_id=(first if n % 2 == 0 else second).id
            )
        session.commit()

        assert [e.action for e in entries(session)] == ["step.4", "step.3", "step.2", "step.1", "step.0"]
        assert [e.action for e in entries(session, study_id=first.id)] == ["step.4", "step.2", "step.0"]
        assert [e.action for e in entries(session, limit=2, offset=1)] == ["step.3", "step.2"]


def test_an_action_is_needed():
    with pytest.raises(ValueError, match="needs an action"):
        record(None, actor="cli:root", action="")  # type: ignore[arg-type]


def test_the_cli_actor_names_the_user():
    assert cli_actor().startswith("cli:")
    assert len(cli_actor()) > len("cli:")


@pytest.fixture
def one_entry(engine) -> int:
    with Session(engine) as session:
        entry = record(session, actor="cli:root", action="study.close", reason="done")
        session.commit()
        assert entry.id is not None
        return entry.id


@pytest.mark.parametrize(
    "statement",
    [
        "UPDATE audit_entry SET reason = 'rewritten'",
        "UPDATE audit_entry SET actor = 'someone else' WHERE id = :id",
        "DELETE FROM audit_entry WHERE id = :id",
        "DELETE FROM audit_entry",
    ],
)
def test_the_database_refuses_to_change_or_delete_an_entry(engine, one_entry, statement):
    with engine.connect() as connection:
        with pytest.raises(sa.exc.DatabaseError, match=APPEND_ONLY):
            connection.execute(sa.text(statement), {"id": one_entry})
        connection.rollback()

    with Session(engine) as session:
        (entry,) = session.exec(select(AuditEntry)).all()
        assert (entry.actor, entry.reason) == ("cli:root", "done")


def test_the_orm_cannot_change_or_delete_an_entry_either(engine, one_entry):
    with Session(engine) as session:
        entry = session.get(AuditEntry, one_entry)
        entry.reason = "rewritten"
        session.add(entry)
        with pytest.raises(sa.exc.DatabaseError, match=APPEND_ONLY):
            session.commit()
        session.rollback()
        session.delete(session.get(AuditEntry, one_entry))
        with pytest.raises(sa.exc.DatabaseError, match=APPEND_ONLY):
            session.commit()
        session.rollback()
        assert session.exec(select(col(AuditEntry.reason))).all() == ["done"]


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)  # SQLite has no TRUNCATE
def test_postgresql_refuses_truncate_too(engine, one_entry):
    with engine.connect() as connection, pytest.raises(sa.exc.DatabaseError, match=APPEND_ONLY):
        connection.execute(sa.text("TRUNCATE audit_entry"))
