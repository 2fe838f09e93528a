"""The experimenter's actions on a participant with real live sessions, through the
participant's API: marking a trial invalid (its step is the participant's next step,
run as a new attempt with a new seed, then the plan goes on where it was), and
withdrawing, deleting data or closing the study while a trial runs (it is stored
as abandoned with why, and its live session stops).

The shortened plan of tests/server/test_participant_api.py (one recorded trial per
system, a 1 s time limit so that each trial ends by timeout on its own; 120 s for a
trial that must still run when the experimenter acts)."""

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
from tests.lab import LAB_CONTACT
from tests.server.admin import admin_post, log_in
from tests.server.test_participant_api import TLX, short_preset, submit_ok, view, wait_for_trial_end


@pytest.fixture
def token(engine, tmp_path) -> str:
    with Session(engine) as session:
        _, (participant,) = create_study(
            session, short_preset(tmp_path), 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=9
        )
        return participant.token


@pytest.fixture
def running(engine, client, tmp_path) -> str:
    """The token of a participant whose first trial runs now (a 120 s limit)."""
    with Session(engine) as session:
        preset = short_preset(tmp_path, limit=120.0)
        _, (participant,) = create_study(
            session, preset, 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=10
        )
        token = participant.token
    for key, body in (("welcome", {}), ("consent", {"consent": True}), ("about-you", {}), ("joystick", {})):
        submit_ok(client, token, key, body)
    submit_ok(client, token, "b1-tutorial", {})
    assert client.post(f"/api/p/{token}/trial").status_code == 200
    assert client.get(f"/api/p/{token}/trial").json()["live"] is True
    return token


def study_and_code(engine, token) -> tuple[int, str]:
    with Session(engine) as session:
        participant = session.exec(select(Participant).where(Participant.token == token)).one()
        return participant.study_id, participant.code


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
    wait_for_trial_end(client, token, started.json())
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


def test_withdrawing_during_a_live_trial_stores_it_abandoned_and_stops_its_session(client, engine, running):
    study_id, code = study_and_code(engine, running)
    url = f"/admin/studies/{study_id}/participants/{code}/withdraw"
    assert admin_post(client, url, data={"confirm": "yes"}).status_code == 303
    (trial,) = trials_of(engine, running)
    assert (trial.outcome, trial.outcome_reason) == ("abandoned", "the participant withdrew")
    assert client.app.state.trials.live(running) is None
    assert client.get(f"/api/p/{running}/trial").status_code == 404
    log = client.get(f"/api/admin/audit?study={study_id}").json()["entries"]
    withdrawn = [entry for entry in log if entry["action"] == "participant.withdraw"]
    assert withdrawn[0]["after"]["abandoned_trials"] == [trial.id]


def test_deleting_data_during_a_live_trial_stops_it_then_deletes_it(client, engine, running):
    study_id, code = study_and_code(engine, running)
    url = f"/admin/studies/{study_id}/participants/{code}/delete-data"
    assert admin_post(client, url, data={"confirm_code": code}).status_code == 303
    assert trials_of(engine, running) == []
    assert client.app.state.trials.live(running) is None


def test_closing_during_a_live_trial_stores_it_abandoned_and_stops_its_session(client, engine, running):
    study_id, _ = study_and_code(engine, running)
    assert admin_post(client, f"/admin/studies/{study_id}/close", data={"confirm": "yes"}).status_code == 303
    (trial,) = trials_of(engine, running)
    assert (trial.outcome, trial.outcome_reason) == ("abandoned", "the study was closed")
    assert client.app.state.trials.live(running) is None
    assert client.post(f"/api/p/{running}/trial").status_code == 409
