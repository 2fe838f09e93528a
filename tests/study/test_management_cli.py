"""The study commands audit what they do as "cli:<user>", in the same transaction as
the change; `pointandgo study close` closes a study once."""

from __future__ import annotations

import getpass

import pytest
from sqlmodel import Session, col, select
from typer.testing import CliRunner

from server.cli import app
from study.storage.tables import AuditEntry, Study
from tests.lab import LAB_CONTACT

runner = CliRunner()


@pytest.fixture
def invoke(database_url):
    def run(*args):
        return runner.invoke(app, ["study", *args], env={"POINTANDGO_DATABASE_URL": database_url})

    return run


def audited(engine) -> list[tuple[str, str, str | None]]:
    with Session(engine) as session:
        entries = session.exec(select(AuditEntry).order_by(col(AuditEntry.id))).all()
        return [(entry.actor, entry.action, entry.participant_code) for entry in entries]


def test_the_study_commands_are_audited_as_the_user_who_ran_them(invoke, engine):
    actor = f"cli:{getpass.getuser()}"
    assert invoke("create", "--preset", "paper-translation-study", "--participants", "1").exit_code == 0
    with Session(engine) as session:
        (study,) = session.exec(select(Study)).all()
    assert invoke("enrol", "--study", str(study.id)).exit_code == 0
    assert invoke("withdraw", "--study", str(study.id), "--code", "P01").exit_code == 0
    assert invoke("exclude", "--study", str(study.id), "--code", "P02").exit_code == 0
    assert invoke("close", "--study", str(study.id)).exit_code == 0
    assert audited(engine) == [
        (actor, "study.create", None),
        (actor, "participant.add", "P01"),
        (actor, "participant.add", "P02"),
        (actor, "participant.withdraw", "P01"),
        (actor, "participant.exclude", "P02"),
        (actor, "study.close", None),
    ]


def test_close_refuses_a_closed_study_in_one_line_and_audits_nothing_more(invoke, engine):
    assert invoke("create", "--preset", "paper-translation-study", "--participants", "0").exit_code == 0
    with Session(engine) as session:
        (study,) = session.exec(select(Study)).all()
    assert invoke("close", "--study", str(study.id)).exit_code == 0
    again = invoke("close", "--study", str(study.id))
    assert again.exit_code == 2
    assert "closed since" in again.output
    assert [action for _, action, _ in audited(engine)] == ["study.create", "study.close"]
    refused = invoke("enrol", "--study", str(study.id))
    assert refused.exit_code == 2
    assert "closed" in refused.output


def test_delete_data_and_invalidate_from_the_command_line_are_audited(invoke, engine):
    from study.participants.progress import finish_trial, start_trial
    from study.storage.tables import Participant, Trial
    from tests.study.test_progress import METRICS, walk_to

    made = invoke(
        "create", "--preset", "paper-translation-study", "--participants", "2", "--contact", LAB_CONTACT
    )
    assert made.exit_code == 0
    with Session(engine) as session:
        (study,) = session.exec(select(Study)).all()
        first, second = session.exec(select(Participant).order_by(col(Participant.id))).all()
        walk_to(session, first, "b1-practice-1")
        trial = start_trial(session, first, "b1-practice-1")
        finish_trial(session, trial.id, "success", METRICS)
        trial_id, code, study_id, second_id = trial.id, second.code, study.id, second.id
    bad = invoke("invalidate", "--trial", str(trial_id), "--reason", " ")
    assert bad.exit_code == 2
    assert "reason" in bad.output
    assert invoke("invalidate", "--trial", str(trial_id), "--reason", "wrong system explained").exit_code == 0
    assert invoke("delete-data", "--study", str(study_id), "--code", code).exit_code == 0
    with Session(engine) as session:
        assert session.get(Trial, trial_id).outcome == "invalidated"
        assert session.get(Participant, second_id).data_deleted_at is not None
    actions = [action for _, action, _ in audited(engine)]
    assert actions[-2:] == ["trial.invalidate", "participant.delete_data"]
