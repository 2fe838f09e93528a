"""Replaying a stored study trial through the admin API: a trial run live, driven by its
page, then played back from the database; the controls behind the login and its CSRF
token; what cannot be replayed is refused in words."""

import json
import time

import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlmodel import Session, col

from controllers import JoystickSample, make_system
from scenes import make_scene
from server.replay import ReplaySpec
from server.settings import Settings
from server.teleop import Teleoperation
from server.webapp.app import create_app
from study.participants.progress import finish_trial, participant_by_token, start_trial
from study.storage.tables import Participant, Study, TickBatch, Trial
from study.ticklog import encode_batch
from tests.server.admin import admin_post, csrf_of, log_in
from tests.server.test_spectate import VISER_PROTOCOL, drive_trial, participant_at_trial
from tests.waiting import until

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

REPLAY_TOLERANCE_M = 1e-3


def _recorded_trial(client, engine) -> int:
    """A study trial run to its time limit, driven by its page with varied input: its id."""
    _, _, _, token = participant_at_trial(engine)
    session = client.app.state.trials.start(token, "b1-trial-1")
    assert drive_trial(client, session.token) == 4000
    trial_id = session.trial.trial_id
    until(lambda: _trial(engine, trial_id).outcome == "timeout", timeout_s=10)
    return trial_id


def _trial(engine, trial_id):
    with Session(engine) as db:
        return db.get(Trial, trial_id)


def _start(client, trial_id):
    return admin_post(client, f"/api/admin/trials/{trial_id}/playback")


def _control(client, playback, body):
    return admin_post(client, playback["control_url"], json=body)


def test_a_stored_trial_plays_back_on_its_logged_path_with_its_controls(admin_client, engine):
    trial_id = _recorded_trial(admin_client, engine)
    page = admin_client.get(f"/admin/trials/{trial_id}/replay")
    assert page.status_code == 200
    assert "png on banana" in page.text, "the real system, on the admin side"
    assert "mode switch" in page.text, "the trial's events, to seek to"
    started = _start(admin_client, trial_id)
    assert started.status_code == 201, started.text
    playback = started.json()
    again = _start(admin_client, trial_id).json()
    assert again["token"] == playback["token"], "the experimenter's open playback"
    state = until(
        lambda: (s := admin_client.get(playback["state_url"]).json())["finished"] and s, timeout_s=30
    )
    assert state["simulated"] == state["ticks"] == _trial(engine, trial_id).ticks
    assert state["max_error_m"] <= REPLAY_TOLERANCE_M, "the replay walks the logged pinch path"
    seek = _control(admin_client, playback, {"action": "seek", "t_s": 1.5}).json()
    assert (seek["tick"], seek["logged"]["tick"], seek["playing"]) == (150, 150, False)
    assert _control(admin_client, playback, {"action": "speed", "speed": 0.25}).json()["speed"] == 0.25
    started_s = time.monotonic()
    assert _control(admin_client, playback, {"action": "play"}).json()["playing"]
    time.sleep(0.4)
    paused = _control(admin_client, playback, {"action": "pause"}).json()
    elapsed_s = time.monotonic() - started_s
    assert 1.5 + 0.25 * 0.4 - 0.01 <= paused["t_s"] <= 1.5 + 0.25 * elapsed_s, "a quarter of real time"
    deleted = admin_client.delete(playback["state_url"], headers={"X-CSRF-Token": csrf_of(admin_client)})
    assert deleted.status_code == 204
    assert admin_client.get(playback["state_url"]).status_code == 404


@pytest.mark.parametrize(
    "body",
    [
        {"action": "seek", "t_s": -1.0},
        {"action": "seek", "t_s": "1.0"},
        {"action": "speed", "speed": 8},
        {"action": "speed", "speed": 0.1},
        {"action": "rewind"},
        {"action": "play", "speed": 2.0},
        {"action": "seek"},
        {"action": "seek", "t_s": 99.0},
    ],
    ids=[
        "negative seek",
        "text seek",
        "too fast",
        "too slow",
        "unknown",
        "extra field",
        "no time",
        "past the end",
    ],
)
def test_a_control_it_does_not_take_is_refused_in_one_line_and_changes_nothing(admin_client, engine, body):
    trial_id = _recorded_trial_fast(engine)
    playback = _start(admin_client, trial_id).json()
    until(lambda: admin_client.get(playback["state_url"]).json()["finished"], timeout_s=20)
    before = _control(admin_client, playback, {"action": "seek", "t_s": 0.2}).json()
    refused = _control(admin_client, playback, body)
    assert refused.status_code == 422
    assert "\n" not in refused.json()["detail"]
    after = admin_client.get(playback["state_url"]).json()
    fields = ("tick", "target_s", "speed", "playing")
    assert [after[f] for f in fields] == [before[f] for f in fields]


# Every refusal of the control in the house style, whatever the field: what
# the field is, what it takes, and what came (short, however long it was); never
# pydantic's own words, nor where in the request the field was.
SEEK_RANGE = "a seek goes to 0 … {duration} s of the trial"
SPEED_RANGE = "a speed is 0.25 to 4 times real time"
ACTIONS = "play, pause, seek or speed"
HUGE = "9" * 10_000
REFUSALS = [
    ({"action": "seek", "t_s": -1}, [SEEK_RANGE, "-1"]),
    ({"action": "seek", "t_s": 1e9}, [SEEK_RANGE]),
    ({"action": "seek", "t_s": "1.0"}, [SEEK_RANGE, '"1.0"']),
    ({"action": "seek", "t_s": "x"}, [SEEK_RANGE, '"x"']),
    ({"action": "seek", "t_s": True}, [SEEK_RANGE, "true"]),
    ({"action": "seek", "t_s": None}, [SEEK_RANGE, "null"]),
    ({"action": "seek", "t_s": [1]}, [SEEK_RANGE]),
    ({"action": "seek"}, [SEEK_RANGE, "t_s"]),
    ({"action": "seek", "t_s": HUGE}, [SEEK_RANGE]),
    (b'{"action": "seek", "t_s": 1e400}', [SEEK_RANGE]),
    (b'{"action": "seek", "t_s": ' + b"9" * 400 + b"}", [SEEK_RANGE]),
    ({"action": "speed", "speed": 100}, [SPEED_RANGE, "100"]),
    ({"action": "speed", "speed": 0.1}, [SPEED_RANGE, "0.1"]),
    ({"action": "speed", "speed": "fast"}, [SPEED_RANGE, '"fast"']),
    ({"action": "speed"}, [SPEED_RANGE, "speed"]),
    ({"action": "rewind"}, [ACTIONS, '"rewind"']),
    ({"action": ["seek"]}, [ACTIONS]),
    ({"action": HUGE}, [ACTIONS]),
    ({}, [ACTIONS]),
    ({"t_s": 1.0}, [ACTIONS]),
    ({"action": "play", "speed": 2.0}, ["play", "speed"]),
    ({"action": "seek", "t_s": 1.0, "speed": 2.0}, ["seek", "speed"]),
    ({"action": "pause", HUGE: 1}, ["pause"]),
    ([], ["JSON object", "[]"]),
    ("play", ["JSON object", '"play"']),
    (None, ["JSON object", "null"]),
    (b"{", ["JSON"]),
    (b"", ["JSON"]),
    (b"[" * 5000, ["JSON"]),
]


def test_every_refused_control_says_what_the_field_takes_in_one_short_sentence(admin_client, engine):
    trial_id = _recorded_trial_fast(engine)
    playback = _start(admin_client, trial_id).json()
    until(lambda: admin_client.get(playback["state_url"]).json()["finished"], timeout_s=20)
    before = _control(admin_client, playback, {"action": "seek", "t_s": 0.2}).json()
    duration = f"{before['duration_s']:.2f}"
    headers = {"X-CSRF-Token": csrf_of(admin_client), "Content-Type": "application/json"}
    wrong = []
    for body, says in REFUSALS:
        raw = body if isinstance(body, bytes) else json.dumps(body).encode()
        refused = admin_client.post(playback["control_url"], content=raw, headers=headers)
        detail = refused.json().get("detail") if refused.status_code == 422 else None
        expected = [part.format(duration=duration) for part in says]
        if (
            not isinstance(detail, str)
            or "\n" in detail
            or len(detail) > 200
            or "Input should" in detail
            or "body." in detail
            or not all(part in detail for part in expected)
        ):
            wrong.append((raw[:60], refused.status_code, refused.text[:300]))
    assert wrong == []
    after = admin_client.get(playback["state_url"]).json()
    fields = ("tick", "target_s", "speed", "playing")
    assert [after[f] for f in fields] == [before[f] for f in fields], "nothing changed"
    assert _control(admin_client, playback, {"action": "speed", "speed": 2}).json()["speed"] == 2, (
        "a good control is still taken"
    )


def _recorded_trial_fast(engine) -> int:
    """A stored trial whose log is a copy of a short made-up one (no live session):
    enough for the API's refusals, which never look at the path."""
    _, _, _, token = participant_at_trial(engine)
    with Session(engine) as db:
        trial = start_trial(db, participant_by_token(db, token), "b1-trial-1")
        spec = ReplaySpec.of_trial(trial)
        teleop = Teleoperation(make_scene(spec.scene), make_system(spec.system, modes=spec.modes))
        ticks = [teleop.reset(seed=spec.seed, noise=spec.noise)]
        ticks += [teleop.tick(JoystickSample(y=0.5)) for _ in range(100)]
        records = [tick.as_record() | {"tick": k} for k, tick in enumerate(ticks)]
        db.add(
            TickBatch(
                trial_id=trial.id,
                preset_version=trial.preset_version,
                seq=0,
                first_tick=0,
                n_ticks=len(records),
                t_first=0.0,
                t_last=records[-1]["t"],
                data=encode_batch(records),
            )
        )
        db.commit()
        finish_trial(db, trial.id, "timeout", ticks=len(records))
        return trial.id


def test_what_cannot_be_replayed_is_refused_in_words(admin_client, engine):
    _, _, _, token = participant_at_trial(engine)
    with Session(engine) as db:
        running = start_trial(db, participant_by_token(db, token), "b1-trial-1").id
    refused = _start(admin_client, running)
    assert (refused.status_code, refused.json()["detail"]) == (409, refused.json()["detail"])
    assert "still running" in refused.json()["detail"]
    page = admin_client.get(f"/admin/trials/{running}/replay")
    assert "Spectate it" in page.text
    assert _start(admin_client, 10_000).status_code == 404
    with Session(engine) as db:
        db.exec(
            sa.update(Trial)
            .where(col(Trial.id) == running)
            .values(outcome="interrupted", ended_at=sa.func.now())
        )
        db.commit()
    no_log = _start(admin_client, running)
    assert no_log.status_code == 409
    assert "no stored log" in no_log.json()["detail"]


def test_a_demo_studys_replay_says_its_log_was_made_up(admin_client, engine):
    trial_id = _recorded_trial_fast(engine)
    page = admin_client.get(f"/admin/trials/{trial_id}/replay")
    assert "was made up" not in page.text
    with Session(engine) as db:
        participant = db.get(Participant, _trial(engine, trial_id).participant_id)
        db.exec(sa.update(Study).where(col(Study.id) == participant.study_id).values(demo=True))
        db.commit()
    page = admin_client.get(f"/admin/trials/{trial_id}/replay")
    assert "This trial's log was made up." in page.text
    assert "data-demo" in page.text


def test_the_playback_api_needs_the_login_and_its_csrf_token(admin_client, engine):
    trial_id = _recorded_trial_fast(engine)
    no_token = admin_client.post(f"/api/admin/trials/{trial_id}/playback")
    assert no_token.status_code == 403
    assert len(admin_client.app.state.playbacks) == 0, "nothing started"
    playback = _start(admin_client, trial_id).json()
    no_token = admin_client.post(playback["control_url"], json={"action": "play"})
    assert no_token.status_code == 403
    assert not admin_client.get(playback["state_url"]).json()["playing"], "nothing changed"
    anonymous = TestClient(admin_client.app)  # no cookie; the app runs already
    assert anonymous.post(f"/api/admin/trials/{trial_id}/playback").status_code == 401
    assert anonymous.get(playback["state_url"]).status_code == 401
    assert anonymous.post(playback["control_url"], json={"action": "play"}).status_code == 401
    page = anonymous.get(f"/admin/trials/{trial_id}/replay", follow_redirects=False)
    assert page.status_code == 303


def test_playbacks_close_with_the_app(database_url, experimenter, engine):
    trial_id = _recorded_trial_fast(engine)
    with TestClient(create_app(Settings(viewer=False, database_url=database_url))) as client:
        assert log_in(client, experimenter.name, experimenter.password).status_code == 303
        _start(client, trial_id)
        playback = next(iter(client.app.state.playbacks._playbacks.values()))
    until(lambda: playback.ended, timeout_s=5)


def test_a_stored_trials_playback_streams_its_view(database_url, experimenter, engine):
    """With the real view: the replay's viser server, relayed."""
    trial_id = _recorded_trial_fast(engine)
    with TestClient(create_app(Settings(viewer=True, database_url=database_url))) as client:
        assert log_in(client, experimenter.name, experimenter.password).status_code == 303
        playback = _start(client, trial_id).json()
        assert client.get(playback["viewer_url"]).status_code == 200
        with client.websocket_connect(
            playback["viewer_socket_path"], subprotocols=[VISER_PROTOCOL]
        ) as socket:
            assert len(socket.receive_bytes()) > 0
            _control(client, playback, {"action": "play"})
            frames = until(lambda: client.get(playback["state_url"]).json()["frames_sent"] > 5, timeout_s=10)
            assert frames
