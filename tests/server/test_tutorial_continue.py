"""A tutorial's Continue ends its free practice only once the step's checks take it
(issue 17, item 18: the practice was ended first, so a refused Continue had ended it,
and a stale tutorial page's Continue ended whatever trial ran, a recorded redo too).
Real database (SQLite and PostgreSQL), real live sessions, the participant's API."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session, col, select

from controllers import SYSTEM_NAMES
from server.settings import Settings
from server.webapp.app import create_app
from study.participants.enrolment import create_study
from study.storage.tables import Participant, Trial
from tests.lab import LAB_CONTACT
from tests.server.test_participant_api import _at_step, short_preset


@pytest.fixture
def token(engine, tmp_path) -> str:
    with Session(engine) as db:
        _, (participant,) = create_study(
            db, short_preset(tmp_path), 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=9
        )
        return participant.token


@pytest.fixture
def client(database_url, token) -> Iterator[TestClient]:
    settings = Settings(viewer=False, max_sessions=2, database_url=database_url)
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def _trial(engine, trial_id) -> Trial:
    with Session(engine) as db:
        trial = db.get(Trial, trial_id)
        assert trial is not None
        return trial


def _queue_redo(engine, token, key) -> None:
    """The experimenter's invalidation of step ``key``'s trial, as stored: the step queued."""
    with Session(engine) as db:
        found = db.exec(select(Participant).where(col(Participant.token) == token)).one()
        found.redo_steps = [key]
        db.add(found)
        db.commit()


def test_a_refused_continue_leaves_the_practice_running_and_a_valid_one_ends_it(client, engine, token):
    _at_step(engine, token, "b1-tutorial")
    started = client.post(f"/api/p/{token}/trial").json()
    practice = client.app.state.trials.live(token)
    refused = client.post(f"/api/p/{token}/steps/b1-tutorial", json={"ready": True})
    assert refused.status_code == 422, refused.text
    assert client.app.state.trials.live(token) is practice, "the same live session runs on"
    assert not practice.ended
    assert _trial(engine, started["trial"]).outcome == "running"
    taken = client.post(f"/api/p/{token}/steps/b1-tutorial", json={})
    assert taken.status_code == 200, taken.text
    assert taken.json()["step"]["key"] == "b1-trial-1"
    assert _trial(engine, started["trial"]).outcome == "abandoned"
    assert practice.ended
    assert client.app.state.trials.live(token) is None


def test_a_continue_the_steps_checks_refuse_ends_no_trial(client, engine, token):
    """A redo of the first block's trial runs while a stale page still shows the second
    block's tutorial: its Continue is out of turn (409), and the redo runs on."""
    _at_step(engine, token, "b2-tutorial")
    _queue_redo(engine, token, "b1-trial-1")
    started = client.post(f"/api/p/{token}/trial").json()
    assert started["step"] == "b1-trial-1"
    redo = client.app.state.trials.live(token)
    refused = client.post(f"/api/p/{token}/steps/b2-tutorial", json={})
    assert refused.status_code == 409, refused.text
    assert "b1-trial-1" in refused.json()["detail"]
    assert _trial(engine, started["trial"]).outcome == "running"
    assert client.app.state.trials.live(token) is redo, "the same live session runs on"
    assert not redo.ended
    status = client.get(f"/api/p/{token}/trial").json()
    assert (status["trial"], status["live"]) == (started["trial"], True)
