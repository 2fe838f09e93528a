"""SCL in a study: the participant's pages and HUD never name it (its one mode is
called "scl"), its tutorial has its own words and picture, and each of its trials
records the weights it ran with."""

from __future__ import annotations

import re
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session, select

from controllers import SYSTEM_NAMES, system_identity
from server.settings import Settings
from server.webapp.app import create_app
from server.webapp.routes.participant_pages import CUES_CAPTION
from study.participants.enrolment import create_study
from study.participants.progress import complete_step
from study.participants.trials import IDENTITY_SETTING
from study.protocol.presets import load_preset_file
from study.storage.tables import Participant, Trial
from tests.lab import LAB_CONTACT
from tests.server.sockets import next_message

ONE_SYSTEM_PRESET = """
version = "test-1"
title = "SCL alone"
tutorial = true
practice_trials = 0
recorded_trials = 1

[[systems]]
name = "scl"

[[tasks]]
scene = "banana"
"""
OPENING = {"welcome": {}, "consent": {"consent": True}, "about-you": {}, "joystick": {}}
NAMED = re.compile(r"\bscl\b|state-conditioned", re.IGNORECASE)


@pytest.fixture
def token(engine, tmp_path) -> str:
    """A participant of a study of SCL alone, at its tutorial."""
    path = tmp_path / "scl-alone.toml"
    path.write_text(ONE_SYSTEM_PRESET)
    with Session(engine) as session:
        _, (participant,) = create_study(
            session, load_preset_file(path), 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES
        )
        for key, body in OPENING.items():
            complete_step(session, participant, key, body)
        return participant.token


@pytest.fixture
def client(database_url, token) -> Iterator[TestClient]:
    settings = Settings(viewer=False, max_sessions=2, database_url=database_url)
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def test_the_tutorial_has_its_own_words_and_picture_and_names_no_system(client, token):
    page = client.get(f"/p/{token}").text
    assert "The stick" in page
    assert "Twisting the stick does nothing" in page
    assert "System A has no modes." in page
    assert CUES_CAPTION in page, "the view's cues are the same for every system"
    assert not NAMED.search(page), NAMED.search(page)
    picture = client.get(f"/p/{token}/tutorial.png")
    assert picture.status_code == 200
    assert picture.content.startswith(b"\x89PNG")


def test_the_participants_json_names_no_system_nor_its_one_mode(client, token):
    view = client.get(f"/api/p/{token}")
    assert view.status_code == 200
    assert view.json()["step"]["kind"] == "tutorial"
    assert view.json()["step"]["modes"] == []  # nothing to switch between
    assert not NAMED.search(view.text), NAMED.search(view.text)


def test_practising_the_hud_names_no_mode_and_the_trial_records_the_weights(client, token, engine):
    started = client.post(f"/api/p/{token}/trial")  # "Try it": the tutorial's free practice
    assert started.status_code == 200, started.text
    page = client.get(f"/p/{token}").text
    assert 'data-mode-count="1"' in page
    assert 'data-twist="unused"' in page  # so the page lists no twist keys
    assert not NAMED.search(page), NAMED.search(page)
    with client.websocket_connect(started.json()["input_url"]) as websocket:
        hud = next_message(websocket, "hud")
    assert (hud["system"], hud["mode"], hud["mode_switches"]) == ("System A", None, 0)
    with Session(engine) as session:
        participant = session.exec(select(Participant).where(Participant.token == token)).one()
        trial = session.exec(select(Trial).where(Trial.participant_id == participant.id)).one()
        assert trial.task == "practice"
        assert trial.settings[IDENTITY_SETTING] == system_identity("scl", "practice")
        assert trial.settings[IDENTITY_SETTING]["scl_weights"] == "banana"
