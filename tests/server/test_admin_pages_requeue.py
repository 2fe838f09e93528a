"""Marking a trial invalid, end to end through the participant's API and a real live
session: the invalidated trial's step is the participant's next step, it runs as a
new attempt with a new seed, and then the plan goes on where it was.

The shortened plan of tests/server/test_participant_api.py (one recorded trial per
system, a 1 s time limit so that each trial ends by timeout on its own)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session, select

from controllers import SYSTEM_NAMES
from server.settings import Settings
from server.webapp.app import create_app
from study.participants.enrolment import create_study
from study.storage.tables import Participant, Trial
from tests.server.admin import admin_post, log_in
from tests.server.test_participant_api import TLX, short_preset, submit_ok, view, wait_for_trial_end


@pytest.fixture
def token(engine, tmp_path) -> str:
    with Session(engine) as session:
        _, (participant,) = create_study(
            session, short_preset(tmp_path), 1, known_systems=SYSTEM_NAMES, seed=9
        )
        return participant.token


@pytest.fixture
def client(database_url, experimenter) -> Iterator[TestClient]:
    """One app for the participant's API and the experimenter's (logged in)."""
    with TestClient(
        create_app(Settings(viewer=False, max_sessions=2, database_url=database_url))
    ) as test_client:
        assert log_in(test_client, experimenter.name, experimenter.password).status_code == 303
        yield test_client


def trials_of(engine, token) -> list[Trial]:
    with Session(engine) as session:
        participant = session.exec(select(Participant).where(Participant.token == token)).one()
        return list(
            session.exec(select(Trial).where(Trial.participant_id == participant.id).order_by(Trial.id))
        )


def run_trial(client, token) -> dict:
    started = client.post(f"/api/p/{token}/trial")
    assert started.status_code == 200, started.text
    wait_for_trial_end(client, token)
    return started.json()


def test_an_invalidated_trial_runs_again_next_as_a_new_attempt(client, engine, token):
    for key, body in (("welcome", {}), ("consent", {"consent": True}), ("about-you", {}), ("joystick", {})):
        submit_ok(client, token, key, body)
    submit_ok(client, token, "b1-tutorial", {})
    assert view(client, token)["step"]["key"] == "b1-trial-1"
    first = run_trial(client, token)
    assert view(client, token)["step"]["key"] == "b1-tlx"

    answer = admin_post(
        client, f"/api/admin/trials/{first['trial']}/invalidate", json={"reason": "phone rang"}
    )
    assert answer.status_code == 200, answer.text

    shown = view(client, token)
    assert shown["step"]["key"] == "b1-trial-1"  # the queued step comes before the plan's TLX
    assert shown["trial"]["outcome"] == "invalidated"
    assert client.post(f"/api/p/{token}/steps/b1-tlx", json=TLX).status_code == 409  # out of turn
    second = run_trial(client, token)
    assert second["step"] == "b1-trial-1"
    assert second["trial"] != first["trial"]

    old, new = [trial for trial in trials_of(engine, token) if trial.step_key == "b1-trial-1"]
    assert (old.outcome, old.outcome_reason) == ("invalidated", "phone rang")
    assert (old.ticks or 0) > 0  # its log stays
    assert new.attempt == old.attempt + 1
    assert new.seed != old.seed
    assert new.outcome == "timeout"
    assert view(client, token)["step"]["key"] == "b1-tlx"  # the plan goes on where it was
