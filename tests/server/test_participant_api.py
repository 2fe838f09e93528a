"""The participant's JSON API, /api/p/{token}, on a real database (SQLite and
PostgreSQL) and real live sessions: a shortened plan walked through the API only.

The plan (one task, two systems, one recorded trial each, a 1 s time limit so that
each trial ends by timeout on its own): welcome, consent, about you, joystick, then
per system a tutorial, the trial, NASA-TLX and Likert, then a ranking and the end.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session, col, select

from controllers import SYSTEM_NAMES
from server.settings import Settings
from server.trials.runner import SERVER_RESTARTED
from server.webapp.app import create_app
from server.webapp.routes.participant_api import BODIES, LikertAnswers, TlxAnswers
from study.participants.enrolment import create_study
from study.participants.invalidation import invalidate_trial
from study.participants.progress import finish_trial, participant_plan, start_trial
from study.participants.trials import interrupt_running
from study.protocol.presets import load_preset_file
from study.protocol.questionnaires import LIKERT_ITEMS, TLX_SUBSCALES
from study.storage.tables import Participant, Ranking, Response, Study, TickBatch, Trial
from tests.lab import LAB_CONTACT

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

SHORT_PRESET = """
version = "test-1"
title = "Shortened study"
description = "One task, two systems, one trial each."
notes = ""
task_order = "paper"
tutorial = true
practice_trials = 0
recorded_trials = 1
questionnaires_per_block = ["tlx", "likert"]
final = "ranking"

[settings]
alpha_deg = 45.0
linear_speed_m_s = 0.10
angular_speed_rad_s = 0.6
trial_time_limit_s = {limit}
pause_threshold_s = 0.1
start_noise = true

[[systems]]
name = "png"
modes = ["translation", "rotation"]

[[systems]]
name = "cartesian"
modes = ["translation", "rotation"]

[[tasks]]
scene = "banana"
"""
TIME_LIMIT_S = 1.0
"""Short, so that each trial ends by timeout (simulated time) within a few seconds."""
TLX = {subscale.key: 5 * (i + 3) for i, subscale in enumerate(TLX_SUBSCALES)}
LIKERT = {item.key: 1 + i for i, item in enumerate(LIKERT_ITEMS)}
TRIAL_END_TIMEOUT_S = 60.0


def short_preset(tmp_path: Path, limit: float = TIME_LIMIT_S):
    path = tmp_path / "short-study.toml"
    path.write_text(SHORT_PRESET.format(limit=limit))
    return load_preset_file(path)


@pytest.fixture
def study(database_url, engine, tmp_path) -> tuple[str, list[Participant]]:
    with Session(engine) as session:
        _, participants = create_study(
            session, short_preset(tmp_path), 2, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=7
        )
        for participant in participants:
            session.refresh(participant)
            session.expunge(participant)
    return database_url, participants


@pytest.fixture
def client(study) -> Iterator[TestClient]:
    database_url, _ = study
    settings = Settings(viewer=False, max_sessions=2, database_url=database_url)
    with TestClient(create_app(settings)) as test_client:
        yield test_client


@pytest.fixture
def token(study) -> str:
    return study[1][0].token


def view(client, token):
    response = client.get(f"/api/p/{token}")
    assert response.status_code == 200, response.text
    return response.json()


def submit(client, token, key, body):
    return client.post(f"/api/p/{token}/steps/{key}", json=body)


def submit_ok(client, token, key, body):
    response = submit(client, token, key, body)
    assert response.status_code == 200, response.text
    return response.json()


def wait_for_trial_end(client, token, started: dict) -> None:
    """Run the trial ``started`` (the API's answer to its start) to its time limit as its
    page would, without input: the page's socket open, and its 3D view shown, which starts
    the trial's clock."""
    deadline = time.monotonic() + TRIAL_END_TIMEOUT_S
    with client.websocket_connect(started["input_url"]) as page:
        page.send_text(json.dumps({"type": "view_shown"}))
        while client.get(f"/api/p/{token}/trial").status_code != 404:
            assert time.monotonic() < deadline, "the trial did not end by its time limit"
            time.sleep(0.2)


def test_every_step_kind_has_a_body_and_the_ratings_are_the_instruments_items():
    assert set(BODIES) == {
        *("welcome", "consent", "about_you", "joystick", "tutorial"),
        *("tlx", "likert", "ranking", "preference", "finish"),
    }
    assert set(TlxAnswers.model_fields) == {subscale.key for subscale in TLX_SUBSCALES}
    assert set(LikertAnswers.model_fields) == {item.key for item in LIKERT_ITEMS}


def test_an_unknown_link_is_404_in_words(client):
    for response in (
        client.get("/api/p/not-a-token"),
        submit(client, "not-a-token", "welcome", {}),
        client.post("/api/p/not-a-token/trial"),
        client.get("/api/p/not-a-token/trial"),
    ):
        assert response.status_code == 404
        assert response.json() == {"detail": "This link is not valid."}


def test_the_view_starts_at_welcome_with_labels_only(client, token):
    shown = view(client, token)
    assert shown["number"] == 1
    assert shown["total"] == 14
    assert shown["step"]["key"] == "welcome"
    assert shown["labels"] == ["System A", "System B"]
    assert shown["trial"] is None


def test_a_step_out_of_turn_is_409_and_names_the_current_step(client, token):
    response = submit(client, token, "consent", {"consent": True})
    assert response.status_code == 409
    assert "welcome" in response.json()["detail"]
    assert view(client, token)["step"]["key"] == "welcome"


@pytest.mark.parametrize(
    ("key", "before", "body"),
    [
        ("welcome", [], {"extra": 1}),
        ("consent", ["welcome"], {"consent": "yes"}),
        ("consent", ["welcome"], {"consent": False}),
        ("consent", ["welcome"], {}),
        ("about-you", ["welcome", "consent"], {"age": "34"}),
        ("about-you", ["welcome", "consent"], {"age": 7}),
        ("about-you", ["welcome", "consent"], {"handedness": "sideways"}),
        ("about-you", ["welcome", "consent"], {"shoe_size": 44}),
        ("joystick", ["welcome", "consent", "about-you"], {"mapping": {"deadZone": 0.1}}),
        ("joystick", ["welcome", "consent", "about-you"], {"mapping": "flight-stick"}),
    ],
)
def test_a_bad_body_is_422_in_one_line_and_changes_nothing(client, token, study, key, before, body):
    answers = {"consent": {"consent": True}}
    for earlier in before:
        submit_ok(client, token, earlier, answers.get(earlier, {}))
    shown = view(client, token)
    response = submit(client, token, key, body)
    assert response.status_code == 422, response.text
    detail = response.json()["detail"]
    assert isinstance(detail, str)
    assert "\n" not in detail
    assert view(client, token) == shown


def test_a_bad_mapping_is_refused_by_its_field(client, token):
    for key, body in (("welcome", {}), ("consent", {"consent": True}), ("about-you", {})):
        submit_ok(client, token, key, body)
    mapping = _mapping()
    mapping["axes"]["x"] = [0, 0]  # a sign of 0
    response = submit(client, token, "joystick", {"mapping": mapping})
    assert response.status_code == 422
    assert "mapping.axes.x" in response.json()["detail"]
    mapping = _mapping()
    mapping["inputs"]["mode"] = [{"key": "Key M"}]
    response = submit(client, token, "joystick", {"mapping": mapping})
    assert response.status_code == 422
    assert "mapping.inputs.mode" in response.json()["detail"]


def _mapping() -> dict:
    """A mapping the joystick page could save: a switch on button 7 as the mode button,
    Space as close, an axis as a one-way twist."""
    return {
        "deadZone": 0.2,
        "axes": {"x": [0, 1], "y": [1, -1], "twist": None},
        "buttons": {"mode": None, "open": 1, "close": 2},
        "twistButtons": None,
        "inputs": {
            "x+": [{"key": "KeyL"}],
            "x-": [{"key": "KeyJ"}],
            "y+": [{"key": "KeyI"}],
            "y-": [{"key": "KeyK"}],
            "twist+": [{"axis": 5, "sign": 1}],
            "twist-": [{"key": "KeyO"}],
            "mode": [{"button": 7}, {"key": "KeyM"}],
            "open": [{"key": "KeyV"}],
            "close": [{"key": "Space"}],
        },
    }


def test_a_participant_walks_the_plan_through_the_api(client, study, engine):
    _database_url, (walker, other) = study
    token = walker.token
    submit_ok(client, token, "welcome", {})
    submit_ok(client, token, "consent", {"consent": True})
    submit_ok(client, token, "about-you", {"age": 40, "handedness": "left", "gender": "woman"})
    shown = submit_ok(client, token, "joystick", {"mapping": _mapping()})
    assert shown["step"]["kind"] == "tutorial"
    seen = [shown]

    for block in (1, 2):
        tutorial = f"b{block}-tutorial"
        assert view(client, token)["step"]["key"] == tutorial
        started = client.post(f"/api/p/{token}/trial")  # "Try it": free practice
        assert started.status_code == 200, started.text
        status_now = client.get(f"/api/p/{token}/trial").json()
        assert status_now["kind"] == "free"
        assert status_now["live"]
        assert status_now["step"] == tutorial
        seen.append(submit_ok(client, token, tutorial, {}))  # Continue ends the practice
        assert client.get(f"/api/p/{token}/trial").status_code == 404

        trial_key = f"b{block}-trial-1"
        assert submit(client, token, trial_key, {}).status_code == 409  # a trial is done by its trial
        first = client.post(f"/api/p/{token}/trial").json()
        again = client.post(f"/api/p/{token}/trial").json()  # a reload joins the same trial
        assert again["trial"] == first["trial"]
        assert first["step"] == trial_key
        assert first["input_url"].startswith("/ws/sessions/")
        wait_for_trial_end(client, token, first)
        after = view(client, token)
        seen.append(after)
        assert after["step"]["key"] == f"b{block}-tlx"

        submit_ok(client, token, f"b{block}-tlx", TLX)
        assert submit_ok(client, token, f"b{block}-tlx", TLX)["step"]["key"] == f"b{block}-likert"  # double
        seen.append(submit_ok(client, token, f"b{block}-likert", LIKERT))

    assert submit(client, token, "ranking", {"order": ["System A", "System A"]}).status_code == 422
    done = submit_ok(client, token, "ranking", {"order": ["System B", "System A"]})
    submit_ok(client, token, "ranking", {"order": ["System B", "System A"]})  # a double submit
    assert done["step"]["kind"] == "finish"
    assert done["status"] == "finished"
    seen.append(done)

    with Session(engine) as session:
        stored = session.exec(select(Participant).where(col(Participant.token) == token)).one()
        assert stored.age == 40
        assert stored.handedness == "left"
        assert stored.consented_at is not None
        assert stored.mapping == _mapping()
        assert stored.dead_zone == 0.2
        responses = session.exec(select(Response).where(col(Response.participant_id) == stored.id)).all()
        by_key = {response.step_key: response for response in responses}
        assert sorted(by_key) == sorted(["about-you", "b1-tlx", "b1-likert", "b2-tlx", "b2-likert"])
        assert len(responses) == 5, "a double submit stores one response"
        assert by_key["b1-tlx"].answers == TLX
        assert by_key["b2-likert"].answers == LIKERT
        assert [by_key["b1-tlx"].system, by_key["b2-tlx"].system] == stored.system_order
        ranking = session.exec(select(Ranking).where(col(Ranking.participant_id) == stored.id)).one()
        assert ranking.systems == list(reversed(stored.system_order))  # System B first
        trials = session.exec(select(Trial).where(col(Trial.participant_id) == stored.id)).all()
        recorded = [trial for trial in trials if trial.kind == "recorded"]
        assert [trial.outcome for trial in recorded] == ["timeout", "timeout"]
        assert sorted(trial.outcome for trial in trials if trial.kind == "free") == ["abandoned", "abandoned"]
        for trial in recorded:
            batches = session.exec(select(TickBatch).where(col(TickBatch.trial_id) == trial.id)).all()
            assert sum(batch.n_ticks for batch in batches) == trial.ticks > 0

    text = json.dumps(seen)
    for name in SYSTEM_NAMES:
        assert f'"{name}"' not in text, f"the real system name {name} reached the participant"
    assert other.token not in text


def test_the_openapi_document_has_the_participant_routes(client):
    paths = client.get("/openapi.json").json()["paths"]
    assert {"/api/p/{token}", "/api/p/{token}/steps/{key}", "/api/p/{token}/trial"} <= set(paths)
    assert paths["/api/p/{token}"]["get"]["tags"] == ["participant"]
    # What a simulated participant must handle is documented.
    assert {"200", "404"} <= set(paths["/api/p/{token}"]["get"]["responses"])
    assert {"200", "404", "409", "422"} <= set(paths["/api/p/{token}/steps/{key}"]["post"]["responses"])
    assert {"200", "404", "409", "503"} <= set(paths["/api/p/{token}/trial"]["post"]["responses"])


def _at_step(engine, token: str, key: str) -> None:
    """Set-up: the participant moved straight to step ``key`` (the steps before it are
    walked in test_a_participant_walks_the_plan_through_the_api)."""
    with Session(engine) as session:
        found = session.exec(select(Participant).where(col(Participant.token) == token)).one()
        found.step = [step.key for step in participant_plan(session, found)].index(key)
        found.status = "active"
        session.add(found)
        session.commit()


@pytest.fixture
def preference_study(database_url, engine, tmp_path) -> tuple[str, str]:
    preset = short_preset(tmp_path).model_copy(update={"final": "preference"})
    with Session(engine) as session:
        _, (participant,) = create_study(
            session, preset, 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=3
        )
        token = participant.token
    return database_url, token


def test_a_preference_is_one_label_and_is_stored_as_the_real_system(preference_study, engine):
    database_url, token = preference_study
    settings = Settings(viewer=False, max_sessions=1, database_url=database_url)
    with TestClient(create_app(settings)) as client:
        _at_step(engine, token, "preference")
        page = client.get(f"/p/{token}")
        assert page.status_code == 200
        assert page.text.count('type="radio" name="choice"') == 2
        assert submit(client, token, "preference", {"choice": "System C"}).status_code == 422
        assert submit(client, token, "preference", {"choice": ["System A"]}).status_code == 422
        done = submit_ok(client, token, "preference", {"choice": "System B"})
        assert done["step"]["kind"] == "finish"
    with Session(engine) as session:
        found = session.exec(select(Participant).where(col(Participant.token) == token)).one()
        ranking = session.exec(select(Ranking).where(col(Ranking.participant_id) == found.id)).one()
        assert ranking.kind == "preference"
        assert ranking.systems == [found.system_order[1]]


@pytest.mark.parametrize(
    ("key", "heading"),
    [
        ("welcome", "Step 1 of 14: Welcome"),
        ("joystick", "Step 4 of 14: Your joystick"),
        ("b1-tutorial", "Step 5 of 14: System A: how it works"),
        ("b1-trial-1", "Step 6 of 14: System A: trial 1 of 1"),
        ("b2-tlx", "Step 11 of 14: System B: how demanding it was"),
        ("b2-likert", "Step 12 of 14: System B: what you think of it"),
        ("ranking", "Step 13 of 14: Rank the systems"),
    ],
)
def test_each_step_has_its_page_named_by_its_step(client, token, engine, key, heading):
    _at_step(engine, token, key)
    page = client.get(f"/p/{token}")
    assert page.status_code == 200
    assert f"<title>{heading} - Robot arm study</title>" in page.text
    assert f"<h1>{heading}</h1>" in page.text
    if key == "ranking":
        assert "System A is the first system you used and System B the second." in page.text
    assert not any(f'"{name}"' in page.text or f">{name}<" in page.text for name in SYSTEM_NAMES)


def _set_mapping(engine, token: str, mapping: dict | None) -> None:
    with Session(engine) as session:
        found = session.exec(select(Participant).where(col(Participant.token) == token)).one()
        found.mapping = mapping
        session.add(found)
        session.commit()


def test_the_pages_before_a_trial_name_the_participants_own_keys(client, token, engine):
    """Issue 18 item 6: the keys and buttons the joystick step learned (a switch on
    button 7 and M for mode, V or button 1 to open, Space or button 2 to close), not
    "the mode button"; and the tutorial says that a tilt held through a switch does
    nothing (item 5)."""
    for key in ("b1-tutorial", "b1-trial-1"):
        _at_step(engine, token, key)
        _set_mapping(engine, token, _mapping())
        text = " ".join(client.get(f"/p/{token}").text.split())
        assert "<kbd>M</kbd> or gamepad button 7 switches" in text
        assert "<kbd>Space</kbd> or gamepad button 2 closes the gripper" in text
        assert "<kbd>V</kbd> or gamepad button 1 opens it" in text
        assert "mode button" not in text
        assert "button</" not in text
        _set_mapping(engine, token, None)  # the preset kept: its buttons and the default keys
        text = " ".join(client.get(f"/p/{token}").text.split())
        assert "<kbd>M</kbd> or gamepad button 0 switches" in text
        assert "<kbd>C</kbd> or gamepad button 2 closes the gripper" in text
        if key == "b1-tutorial":
            assert "After a switch the stick does nothing in the new mode until you let go of it once" in text


def test_a_cut_off_practice_is_said_on_the_tutorial_page_which_offers_it_again(client, token, engine):
    """A tutorial's free practice cut off (its instance stopped with it running, and the
    one that found it so interrupted it) leaves the participant at the tutorial: the page
    says so and offers Try it again. The page of a running practice says nothing of it."""
    submit_ok(client, token, "welcome", {})
    submit_ok(client, token, "consent", {"consent": True})
    submit_ok(client, token, "about-you", {"age": 40, "handedness": "left", "gender": "woman"})
    submit_ok(client, token, "joystick", {"mapping": _mapping()})
    assert client.post(f"/api/p/{token}/trial").status_code == 200  # "Try it"
    practising = client.get(f"/p/{token}").text
    assert 'class="live"' in practising
    assert 'id="cut-off-notice"' not in practising
    with Session(engine) as db:
        assert interrupt_running(db, SERVER_RESTARTED) == 1
    assert client.get(f"/api/p/{token}/trial").status_code == 404, "what the page's watch finds"
    page = client.get(f"/p/{token}").text
    assert 'id="cut-off-notice"' in page
    assert 'id="start-trial"' in page, "Try it again"
    assert view(client, token)["step"]["key"] == "b1-tutorial", "the step is still to do"


def test_each_tutorial_says_how_to_keep_a_tip_only_where_the_tip_goes_home(client, token, engine):
    """Under the paper's position control "exiting rotation mode sets the new orientation"
    and a stick let go turns the tool back home: a tip is kept only by pressing mode while
    still tilting (then the new mode waits for the stick to be let go). Point and Go's
    tutorial says so with the participant's own mode keys; the systems whose tip stays
    when the stick is let go (png-vel, Cartesian) or that have no modes (SCL) do not."""
    _set_mapping(engine, token, _mapping())
    with Session(engine) as session:
        found = session.exec(select(Participant).where(col(Participant.token) == token)).one()
        tutorials = [step for step in participant_plan(session, found) if step.kind == "tutorial"]
    said = {}
    for step in tutorials:
        _at_step(engine, token, step.key)
        _set_mapping(engine, token, _mapping())
        text = " ".join(client.get(f"/p/{token}").text.split())
        said[step.system] = (
            "To keep a tip, press <kbd>M</kbd> or gamepad button 7 while still holding the tilt; then let go."
            in text
        )
    assert said.pop("png") is True
    assert said, "the study has other systems' tutorials"
    assert not any(said.values()), said


def test_the_tutorial_picture_has_a_neutral_address_and_is_there_only_at_a_tutorial(client, token, engine):
    assert client.get(f"/p/{token}/tutorial.png").status_code == 404
    _at_step(engine, token, "b1-tutorial")
    picture = client.get(f"/p/{token}/tutorial.png")
    assert picture.status_code == 200
    assert picture.headers["content-type"] == "image/png"
    assert picture.content.startswith(b"\x89PNG")


@pytest.mark.parametrize("path", ["/p/not-a-token", "/p/not-a-token/tutorial.png"])
def test_an_unknown_link_is_a_participant_page_that_leads_nowhere_else(client, path):
    page = client.get(path)
    assert page.status_code == 404
    assert "<title>This link is not valid - Robot arm study</title>" in page.text
    assert 'href="/"' not in page.text
    assert "pointandgo" not in page.text


@pytest.mark.parametrize("status", ["withdrawn", "excluded"])
def test_a_participant_who_has_left_has_a_link_like_a_wrong_one(client, token, engine, status):
    """Issue 19: no answer tells a closed link from one nobody has (docs/security.md)."""
    with Session(engine) as session:
        found = session.exec(select(Participant).where(col(Participant.token) == token)).one()
        found.status = status
        session.add(found)
        session.commit()
    for path in (f"/p/{token}", f"/p/{token}/tutorial.png"):
        left, wrong = client.get(path), client.get(path.replace(token, "nobody-has-this-token"))
        assert left.status_code == wrong.status_code == 404
        assert left.text == wrong.text
    for method, route in (("GET", ""), ("POST", "/steps/welcome"), ("POST", "/trial"), ("GET", "/trial")):
        left = client.request(method, f"/api/p/{token}{route}", json={} if method == "POST" else None)
        assert (left.status_code, left.json()) == (404, {"detail": "This link is not valid."}), route
    with Session(engine) as session:
        found = session.exec(select(Participant).where(col(Participant.token) == token)).one()
        assert (found.status, found.consented_at) == (status, None), "and nothing changed"


def test_a_participant_of_a_closed_study_sees_so_and_changes_nothing(client, token, engine):
    with Session(engine) as session:
        found = session.exec(select(Participant).where(col(Participant.token) == token)).one()
        study = session.get(Study, found.study_id)
        study.closed_at = datetime.now(UTC)
        session.add(study)
        session.commit()
    page = client.get(f"/p/{token}")
    assert page.status_code == 200
    assert "<h1>Your part in this study has ended</h1>" in page.text
    assert "Step 1 of" not in page.text
    assert submit(client, token, "welcome", {}).status_code == 409
    assert client.post(f"/api/p/{token}/trial").status_code == 409
    assert view(client, token)["number"] == 1


@pytest.fixture
def rotation_study(database_url, engine) -> tuple[str, str]:
    with Session(engine) as session:
        _, (participant,) = create_study(
            session, "paper-rotation-study", 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=5
        )
        token = participant.token
    return database_url, token


def test_a_one_mode_tutorial_says_nothing_of_switching_modes(rotation_study, engine):
    database_url, token = rotation_study
    settings = Settings(viewer=False, max_sessions=1, database_url=database_url)
    with Session(engine) as session, TestClient(create_app(settings)) as client:
        found = session.exec(select(Participant).where(col(Participant.token) == token)).one()
        tutorials = [step for step in participant_plan(session, found) if step.kind == "tutorial"]
        assert len(tutorials) == 3
        for step in tutorials:
            _at_step(engine, token, step.key)
            text = client.get(f"/p/{token}").text
            assert "has one mode" in text
            assert "To keep a tip" not in text
            assert "switches between them" not in text
            assert "Blue:" not in text, "the caption says only what the rotation mode uses"
            if step.system == "png":
                assert "Home is how the gripper is held at the start." in text


def test_the_welcome_and_the_consent_say_what_this_study_has(rotation_study, engine, client, token):
    """The shortened study: questions after each system and a ranking; the rotation study:
    three systems and a ranking, no questions after each."""
    for page in (client.get(f"/p/{token}").text, _consent_page(client, token)):
        assert "ranking" in page or "in order" in page
    _, rotation_token = rotation_study
    welcome = client.get(f"/p/{rotation_token}").text
    assert "System A, System B and System C" in welcome
    assert "After using each system" not in welcome
    # tests/study/test_duration.py works the rotation study's 40 and 55 minutes out by hand.
    said = " ".join(welcome.split())
    assert "The study takes about 40 minutes, breaks not counted (up to 55 minutes if every run" in said
    consent = _consent_page(client, rotation_token)
    assert "questions after each system" not in consent
    assert "Your ranking of the systems." in consent


def test_a_participant_sent_back_to_redo_a_trial_is_told_why_before_it(client, token, engine):
    """Issue 18, item 11: a trial marked invalid queues its step; the participant's
    page says a trial of System A has to be run again, before its Start (and not the
    experimenter's reason, which may name anything)."""
    _at_step(engine, token, "b1-trial-1")
    assert "has to be run again" not in client.get(f"/p/{token}").text, "not for a first run"
    with Session(engine) as session:
        found = session.exec(select(Participant).where(col(Participant.token) == token)).one()
        trial = start_trial(session, found, "b1-trial-1")
        finish_trial(session, trial.id, "timeout")
        invalidate_trial(session, trial.id, "the cartesian arm glitched", actor="cli:tester")
    shown = view(client, token)
    assert (shown["step"]["key"], shown["redo"]) == ("b1-trial-1", True)
    page = client.get(f"/p/{token}").text
    notice = page.index("A trial of System A has to be run again")
    assert notice < page.index('id="start-trial"'), "said before the Start button"
    assert "glitched" not in page, "not the experimenter's reason"
    assert "cartesian" not in page


def _consent_page(client, token: str) -> str:
    if "Step 1 of" in client.get(f"/p/{token}").text:
        submit_ok(client, token, "welcome", {})
    return client.get(f"/p/{token}").text


STUDY_DOC = Path(__file__).parents[2] / "docs" / "study.md"


def documented_bodies() -> list[tuple[str, Any]]:
    """(step kind, body) for every example of docs/study.md's "Bodies by step kind" table."""
    text = STUDY_DOC.read_text(encoding="utf-8")
    table = text[text.index("Bodies by step kind") :].split("\n\n")[1]
    rows = re.findall(r"^\| ((?:`\w+`(?:, )?)+) \| `(.+?)` \|", table, flags=re.MULTILINE)
    return [(kind, json.loads(example)) for kinds, example in rows for kind in re.findall(r"`(\w+)`", kinds)]


def test_the_documented_bodies_are_those_the_api_takes(study, preference_study, engine):
    """Issue 17: docs/study.md gave the joystick step a top-level dead_zone, which the API
    refuses (the dead zone is the mapping's deadZone). Every example there is posted
    to a step of its kind and must be taken."""
    documented = documented_bodies()
    assert {kind for kind, _ in documented} == set(BODIES), "every step kind's body is documented"
    _, (first, _) = study
    tokens = {kind: first.token for kind in BODIES} | {"preference": preference_study[1]}
    settings = Settings(viewer=False, max_sessions=1, database_url=study[0])
    with TestClient(create_app(settings)) as client:
        for kind, body in documented:
            with Session(engine) as session:
                found = session.exec(select(Participant).where(col(Participant.token) == tokens[kind])).one()
                key = next(step.key for step in participant_plan(session, found) if step.kind == kind)
            _at_step(engine, tokens[kind], key)
            response = submit(client, tokens[kind], key, body)
            assert response.status_code == 200, f"{kind} {body}: {response.text}"
