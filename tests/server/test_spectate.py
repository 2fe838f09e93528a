"""Spectating a live trial: view-only (a watcher's viser messages never reach the scene
but its camera's, and a spectator neither drives nor counts as the participant's page),
behind the login, with a HUD that follows the running trial."""

import asyncio
import itertools
import json
import math
import threading
import time

import msgspec
import pytest
from fastapi import FastAPI, WebSocket
from fastapi.testclient import TestClient
from sqlmodel import Session
from starlette.websockets import WebSocketDisconnect
from viser import _messages as viser_messages

from controllers import SYSTEM_NAMES
from scenes import make_scene
from server.instances.names import routed
from server.live.viewer import SceneViewer
from server.settings import Settings
from server.trials.runner import page_away
from server.webapp.app import create_app
from server.webapp.routes.viewer import (
    VIEW_ONLY_MAX_BYTES,
    accept_viewer,
    relay,
    view_only_message,
)
from study.participants.enrolment import create_study
from study.participants.progress import complete_step
from study.protocol.presets import Preset, StudySettings, SystemSpec, TaskSpec
from study.storage.tables import Trial
from tests.lab import LAB_CONTACT
from tests.server.admin import log_in
from tests.server.test_camera_relay import REPORT
from tests.waiting import until

VISER_PROTOCOL = f"viser-v{__import__('viser').__version__}"
FIRST_STEPS = (("welcome", {}), ("consent", {"consent": True}), ("about-you", {}), ("joystick", {}))
TIME_LIMIT_S = 2.0


def _camera_message() -> bytes:
    """What viser's client sends as its camera moves (msgpack, with its type)."""
    return msgspec.msgpack.encode(REPORT)


ACTING_MESSAGES = {
    "a GUI update": {"type": "GuiUpdateMessage", "uuid": "x", "updates": {"value": 1}},
    "a click": {
        "type": "SceneNodeClickMessage",
        "name": "/bodies/link1",
        "instance_index": None,
        "ray_origin": [0.0, 0.0, 1.0],
        "ray_direction": [0.0, 0.0, -1.0],
        "screen_pos": [0.5, 0.5],
        "modifier": None,
    },
    "a share-link request": {"type": "ShareUrlRequest"},
}
"""What else viser's client can send, each of which can act on the server."""


@pytest.mark.parametrize("name", list(ACTING_MESSAGES))
def test_a_watcher_sends_its_camera_and_nothing_else(name):
    assert view_only_message(_camera_message())
    assert not view_only_message(msgspec.msgpack.encode(ACTING_MESSAGES[name]))


@pytest.mark.parametrize(
    "data",
    [b"", b"\xc1\xc1", msgspec.msgpack.encode([1, 2]), b"\x00" * (VIEW_ONLY_MAX_BYTES + 1)],
    ids=["empty", "not msgpack", "not a message", "too large"],
)
def test_what_is_not_a_camera_message_is_dropped(data):
    assert not view_only_message(data)


# ---- the relay against a real viser server ---------------------------------------


@pytest.fixture(scope="module")
def viewer():
    """A scene's viser server on loopback, noting what reaches it from its clients."""
    scene = make_scene("banana")
    view = SceneViewer(scene.model, scene.data, display_hz=30)
    reached: list[str] = []
    for kind in (
        viser_messages.ViewerCameraMessage,
        viser_messages.GuiUpdateMessage,
        viser_messages.SceneNodeClickMessage,
        viser_messages.ShareUrlRequest,
    ):
        view.server._websock_server.register_handler(
            kind, lambda _, message: reached.append(type(message).__name__)
        )
    yield view, reached
    view.close()


def _relay_app(port: int) -> FastAPI:
    app = FastAPI()

    @app.websocket("/view")
    async def view(websocket: WebSocket) -> None:
        await relay(websocket, port, await accept_viewer(websocket))

    return app


def test_the_relay_passes_on_the_camera_and_nothing_that_acts_on_the_server(viewer):
    """The relay every view goes through (the participant's, a spectator's, a replay's)."""
    view, reached = viewer
    reached.clear()
    with (
        TestClient(_relay_app(view.port)) as client,
        client.websocket_connect("/view", subprotocols=[VISER_PROTOCOL]) as socket,
    ):
        assert len(socket.receive_bytes()) > 0, "the scene comes through"
        for message in ACTING_MESSAGES.values():
            socket.send_bytes(msgspec.msgpack.encode(message))
        socket.send_bytes(_camera_message())
        until(lambda: "ViewerCameraMessage" in reached, timeout_s=5)  # after every message before it
        time.sleep(0.1)
    assert reached == ["ViewerCameraMessage"], "only the camera reached viser"


def test_without_the_relay_those_messages_would_act(viewer):
    """The check has teeth: sent to viser directly, the same messages reach its handlers
    (not the share-link request here: viser would try to open a public tunnel)."""
    view, reached = viewer
    reached.clear()

    async def direct():
        import websockets

        async with websockets.connect(
            f"ws://127.0.0.1:{view.port}", subprotocols=[websockets.Subprotocol(VISER_PROTOCOL)]
        ) as upstream:
            for name, message in ACTING_MESSAGES.items():
                if name != "a share-link request":
                    await upstream.send(msgspec.msgpack.encode(message))
            await upstream.send(_camera_message())
            deadline = time.monotonic() + 5
            while "ViewerCameraMessage" not in reached and time.monotonic() < deadline:
                await asyncio.sleep(0.02)
            await asyncio.sleep(0.1)

    asyncio.run(direct())
    acted = sorted(kind for kind in reached if kind != "ViewerCameraMessage")
    assert acted == ["GuiUpdateMessage", "SceneNodeClickMessage"]


# ---- spectating a study trial ------------------------------------------------------


def study_preset(time_limit_s: float = TIME_LIMIT_S) -> Preset:
    """One system with both modes (Point and Go) on the banana scene, two recorded trials."""
    return Preset(
        name="spectate-test",
        version="1.0",
        title="Spectating and replay",
        systems=[SystemSpec(name="png")],
        tasks=[TaskSpec(scene="banana")],
        tutorial=False,
        practice_trials=0,
        recorded_trials=2,
        settings=StudySettings(trial_time_limit_s=time_limit_s, pause_threshold_s=0.1),
    )


def participant_at_trial(engine, time_limit_s: float = TIME_LIMIT_S):
    """A participant at their first trial step: (study id, participant id, code, token)."""
    with Session(engine) as db:
        study, (participant,) = create_study(
            db, study_preset(time_limit_s), 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=3
        )
        for key, body in FIRST_STEPS:
            complete_step(db, participant, key, body)
        return study.id, participant.id, participant.code, participant.token


def drive_trial(client, session_token: str, stop: threading.Event | None = None) -> int:
    """The participant's page: varied input on the input socket (the stick about, two
    mode switches, the gripper closed) until the trial's end is stored; the close code."""
    started = time.monotonic()
    with client.websocket_connect(f"/ws/sessions/{session_token}/input") as socket:
        try:
            # The presses by message, not by the clock: the loop runs at the HUD's pace
            # (ten a second, slower on a loaded machine), which a window of wall time can miss.
            for sent in itertools.count():
                if stop is not None and stop.is_set():
                    break
                t = time.monotonic() - started
                buttons = ["mode"] if sent in (5, 12) else ["close"] if sent == 9 else []
                axes = [0.6 * math.sin(3 * t), 0.7 * math.cos(2 * t), 0.3 * math.sin(5 * t)]
                socket.send_text(json.dumps({"type": "input", "axes": axes, "buttons": buttons}))
                socket.receive_json()  # the HUD, ten times a second
        except WebSocketDisconnect as closed:
            return closed.code
    return 0


def watched(client: TestClient, participant_id: int) -> str:
    """What a spectator of the participant's trial on this app's instance asks for."""
    return routed(client.app.state.settings.instance, str(participant_id))


def test_the_hud_follows_the_running_trial_then_says_how_it_ended(admin_client, engine):
    _, participant_id, _, token = participant_at_trial(engine)
    hud_url = f"/api/admin/spectate/{watched(admin_client, participant_id)}"
    idle = admin_client.get(hud_url).json()
    assert (idle["live"], idle["trial"], idle["last_ended"]) == (False, None, None)
    session = admin_client.app.state.trials.start(token, "b1-trial-1")
    closed: list[int] = []
    page = threading.Thread(target=lambda: closed.append(drive_trial(admin_client, session.token)))
    page.start()
    try:
        first = until(
            lambda: (h := admin_client.get(hud_url).json())["live"] and h["trial"]["page_connected"] and h
        )
        time.sleep(0.3)
        later = admin_client.get(hud_url).json()
    finally:
        page.join()
    trial = first["trial"]
    assert (trial["id"], trial["system"], trial["label"], trial["step_key"]) == (
        session.trial.trial_id,
        "png",
        "System A",
        "b1-trial-1",
    ), "the real system and the label the participant sees"
    assert later["trial"]["state"]["t"] > trial["state"]["t"], "the state moves with the trial"
    assert trial["state"]["time_limit_s"] == TIME_LIMIT_S
    assert closed == [4000], "the trial ran to its end, driven by its page"
    ended = until(lambda: not (h := admin_client.get(hud_url).json())["live"] and h["last_ended"] and h)
    assert (ended["last_ended"]["id"], ended["last_ended"]["outcome"]) == (trial["id"], "timeout")
    session = admin_client.app.state.trials.start(token, "b1-trial-2")
    following = admin_client.get(hud_url).json()
    assert following["live"], "the next trial shows as it starts"
    assert following["trial"]["id"] == session.trial.trial_id != trial["id"]


GRACE_S = 3.0
"""The short grace of a trial whose page has gone: long enough that the spectator's first
look, on a loaded machine, comes while the trial still runs (at 1 s, one came after)."""


@pytest.fixture
def short_grace_client(database_url, experimenter):
    settings = Settings(
        viewer=False, max_sessions=2, database_url=database_url, trial_reconnect_grace_s=GRACE_S
    )
    with TestClient(create_app(settings)) as client:
        assert log_in(client, experimenter.name, experimenter.password).status_code == 303
        yield client


def test_a_spectator_is_not_the_participants_page(short_grace_client, engine):
    """Watching a trial whose page has gone does not keep it alive: it is interrupted
    after the grace, as if nobody watched, and the spectator never drove it."""
    client = short_grace_client
    _, participant_id, _, token = participant_at_trial(engine, time_limit_s=60.0)
    session = client.app.state.trials.start(token, "b1-trial-1")
    hud_url = f"/api/admin/spectate/{watched(client, participant_id)}"
    huds = []
    deadline = time.monotonic() + 20.0  # the grace, the watch period, a loaded machine
    while time.monotonic() < deadline and (not huds or not huds[-1]["last_ended"]):
        huds.append(client.get(hud_url).json())
        time.sleep(0.1)
    assert huds[0]["live"], "the spectator saw the trial run"
    assert not any(h["trial"]["page_connected"] for h in huds if h["trial"]), "and never drove it"
    with Session(engine) as db:
        trial = db.get(Trial, session.trial.trial_id)
    assert (trial.outcome, trial.outcome_reason) == ("interrupted", page_away(GRACE_S))
    assert huds[-1]["last_ended"]["outcome"] == "interrupted"


def test_the_spectate_page_names_the_participant_and_loads_its_script(admin_client, engine):
    study_id, participant_id, code, _ = participant_at_trial(engine)
    page = admin_client.get(f"/admin/studies/{study_id}/participants/{code}/spectate")
    assert page.status_code == 200
    assert f"Spectating {code}" in page.text
    assert f'data-hud-url="/api/admin/spectate/{watched(admin_client, participant_id)}"' in page.text
    assert "/static/admin-live.js" in page.text
    missing = admin_client.get(f"/admin/studies/{study_id}/participants/P99/spectate")
    assert missing.status_code == 404


def test_spectating_refuses_anonymous_users_and_participants(database_url, engine):
    study_id, participant_id, code, token = participant_at_trial(engine)
    with TestClient(create_app(Settings(viewer=False, database_url=database_url))) as client:
        assert client.get(f"/api/p/{token}").status_code == 200, "a participant, on their own link"
        key = watched(client, participant_id)
        assert client.get(f"/api/admin/spectate/{key}").status_code == 401
        page = client.get(f"/admin/studies/{study_id}/participants/{code}/spectate", follow_redirects=False)
        assert page.status_code == 303
        assert page.headers["location"].startswith("/admin/login")
        assert client.get(f"/admin/spectate/{key}/viewer/", follow_redirects=False).status_code == 303
        with (
            pytest.raises(WebSocketDisconnect) as refused,
            client.websocket_connect(f"/admin/spectate/{key}/viewer", subprotocols=[VISER_PROTOCOL]),
        ):
            pass
        assert refused.value.code == 1008


def test_a_spectators_view_of_a_live_trial_is_the_trials_own_and_drives_nothing(
    database_url, engine, experimenter
):
    """With the real view: the spectator's relay brings the trial's scene, and its socket
    is no driver of the session (the participant's input socket is the only one)."""
    _, participant_id, _, token = participant_at_trial(engine, time_limit_s=60.0)
    settings = Settings(viewer=True, max_sessions=1, database_url=database_url)
    with TestClient(create_app(settings)) as client:
        assert log_in(client, experimenter.name, experimenter.password).status_code == 303
        session = client.app.state.trials.start(token, "b1-trial-1")
        with client.websocket_connect(
            f"/admin/spectate/{watched(client, participant_id)}/viewer", subprotocols=[VISER_PROTOCOL]
        ) as socket:
            assert len(socket.receive_bytes()) > 0, "viser's scene, from the trial's own server"
            for message in ACTING_MESSAGES.values():
                socket.send_bytes(msgspec.msgpack.encode(message))
            socket.send_bytes(_camera_message())
            time.sleep(0.3)
            assert not client.app.state.drivers.driving(session.token)
            assert session.state()["mode_switches"] == 0
        assert not session.ended, "the trial runs on"
