"""Issue 9, Durability: a real `pointandgo serve` killed with SIGKILL mid-trial loses at
most the last second of samples and no trial, answer or event before it; on restart
the trial is interrupted, the participant is at the same step and runs it again.

The participant is driven through the JSON API and the input websocket, as a page
drives them; the database is read directly, by another engine, after the kill."""

import asyncio
import json
import os
import signal
import subprocess
import sys
import urllib.request

import psutil
import pytest
import websockets
from sqlmodel import Session, col, select

from server.background import running_server
from server.simprocess.child import STATE_PERIOD_S
from server.trials.runner import SERVER_RESTARTED
from study.storage.database import make_engine
from study.storage.tables import Participant, Response, TickBatch, Trial, TrialEvent
from study.ticklog import decode_batch
from tests.databases import sqlite_url
from tests.lab import LAB_CONTACT
from tests.waiting import GONE_WITHIN_S, all_gone, until

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

DRIVE_S = 2.5
"""Input sent over the websocket before the kill [s], at least."""
AFTER_PRESSES_S = 1.5
"""The presses end at least this long before the kill: more than the second that may be lost."""
NEXT_HUD_S = 2.0
"""The HUD comes ten times a second; a session that sends none for this long is broken."""
LOSS_BOUND_S = 1.0
"""The issue's bound: at most the last second of samples is lost."""
ABOUT_YOU = {"age": 34, "gender": "", "handedness": "right", "robot_experience": "none"}
STUDY_CREATE = (sys.executable, "-m", "server.cli", "study", "create")


@pytest.fixture
def environment(tmp_path):
    """The server's settings: a SQLite file of the test's own, sessions without their 3D
    view (the bots' study kills a server whose sessions have theirs: tests/bot/bot_study.py)."""
    return {"POINTANDGO_DATABASE_URL": sqlite_url(tmp_path / "study.db"), "POINTANDGO_VIEWER": "false"}


def _api(url, path, body=None):
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(f"{url}{path}", data=data, headers={"content-type": "application/json"})
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.loads(response.read())


def _create_study(environment):
    """One participant of the paper's user study (`pointandgo study create`); their token."""
    made = subprocess.run(
        [
            *STUDY_CREATE,
            "--preset",
            "paper-user-study",
            "--participants",
            "1",
            "--contact",
            LAB_CONTACT,
            "--json",
        ],
        env={**os.environ, **environment},
        capture_output=True,
        text=True,
        check=True,
    )
    (participant,) = json.loads(made.stdout)["participants"]
    return participant["link"].rsplit("/", 1)[1]


def _walk_to_the_first_trial(url, token):
    """Welcome, consent, about you, the joystick check and the first system's tutorial."""
    for key, body in (
        ("welcome", {}),
        ("consent", {"consent": True}),
        ("about-you", ABOUT_YOU),
        ("joystick", {"mapping": None}),
    ):
        _api(url, f"/api/p/{token}/steps/{key}", body)
    tutorial = _api(url, f"/api/p/{token}")["step"]
    assert tutorial["kind"] == "tutorial"
    view = _api(url, f"/api/p/{token}/steps/{tutorial['key']}", {})
    assert view["step"]["kind"] == "trial"
    return view["step"]["key"]


FORWARD = {"type": "input", "axes": [0.0, 0.6, 0.0]}
NEUTRAL = {"type": "input", "axes": [0.0, 0.0, 0.0]}
SWEEP = {"type": "input", "axes": [0.3, 0.0, 0.0]}
PRESSES = (
    [FORWARD] * 24
    + [{**NEUTRAL, "buttons": ["mode"]}] * 3
    + [NEUTRAL] * 15
    + [{**NEUTRAL, "buttons": ["close"]}] * 3
    + [NEUTRAL] * 5
)
"""The drive's first 50 messages (0.8 s at 60 Hz): forward, a mode press and release,
the gripper closed; then a slow sweep until the kill. By message, not by the clock,
so that a loaded machine's late wake-ups drop no press."""


def _message(number):
    return PRESSES[number] if number < len(PRESSES) else SWEEP


async def _drive_then_kill(ws_url, server_pid):
    """Send input at 60 Hz for DRIVE_S, then SIGKILL the server as soon as the next HUD
    comes; the last HUD before the kill."""
    async with websockets.connect(ws_url) as socket:
        loop = asyncio.get_running_loop()
        start = loop.time()
        latest = {}

        async def read():
            async for text in socket:
                message = json.loads(text)
                if message["type"] == "hud":
                    latest.update(message)

        reader = asyncio.create_task(read())
        sent, pressed_at = 0, None

        def driving():
            now = loop.time()
            return now - start < DRIVE_S or pressed_at is None or now - pressed_at < AFTER_PRESSES_S

        while driving():
            await socket.send(json.dumps(_message(sent)))
            sent += 1
            if sent == len(PRESSES):
                pressed_at = loop.time()
            await asyncio.sleep(1 / 60)
        seen = latest.get("t")
        deadline = loop.time() + NEXT_HUD_S
        while latest.get("t") == seen and loop.time() < deadline:
            await asyncio.sleep(0.001)
        assert latest.get("t") != seen, f"no new HUD within {NEXT_HUD_S} s"
        last_hud = dict(latest)
        os.kill(server_pid, signal.SIGKILL)
        reader.cancel()
    return last_hud


def _server_process(url):
    port = url.rsplit(":", 1)[1]
    return next(child for child in psutil.Process().children() if port in child.cmdline())


def test_a_server_killed_mid_trial_loses_at_most_a_second_and_resumes_the_participant(environment):
    engine = make_engine(environment["POINTANDGO_DATABASE_URL"])
    with running_server(environment=environment) as url:
        token = _create_study(environment)
        key = _walk_to_the_first_trial(url, token)
        started = _api(url, f"/api/p/{token}/trial", {})
        server = _server_process(url)
        processes = server.children(recursive=True)  # its fork server and the trial's session
        ws_url = url.replace("http", "ws", 1) + started["input_url"]
        last_hud = asyncio.run(_drive_then_kill(ws_url, server.pid))
        until(lambda: not server.is_running() or server.status() == psutil.STATUS_ZOMBIE, timeout_s=5.0)
    assert len(processes) >= 2, "the server had its fork server and the trial's session"
    until(lambda: all_gone(processes), timeout_s=GONE_WITHIN_S)

    with Session(engine) as db:
        participant = db.exec(select(Participant).where(col(Participant.token) == token)).one()
        trial = db.get(Trial, started["trial"])
        batches = list(
            db.exec(select(TickBatch).where(col(TickBatch.trial_id) == trial.id).order_by(col(TickBatch.seq)))
        )
        events = list(db.exec(select(TrialEvent).where(col(TrialEvent.trial_id) == trial.id)))
        responses = list(db.exec(select(Response).where(col(Response.participant_id) == participant.id)))
    assert (trial.step_key, trial.outcome, trial.attempt) == (key, "running", 1), "the trial is not lost"
    assert participant.consented_at is not None
    assert (participant.age, participant.handedness, participant.robot_experience) == (34, "right", "none")
    assert [(r.step_key, r.answers["age"]) for r in responses] == [("about-you", 34)]
    records = [record for batch in batches for record in decode_batch(batch.data)]
    assert [batch.seq for batch in batches] == list(range(len(batches)))
    assert [record["tick"] for record in records] == list(range(len(records))), "no tick lost in between"
    trial_time_at_kill_s = last_hud["t"] + STATE_PERIOD_S
    assert records[-1]["t"] >= trial_time_at_kill_s - LOSS_BOUND_S, "at most the last second is lost"
    kinds = [event.kind for event in events]
    assert kinds.count("start") == 1
    assert last_hud["mode_switches"] == 1
    assert kinds.count("mode_switch") == 1, "the press made more than a second before the kill"
    assert last_hud["gripper_command"] == 1.0
    assert "gripper" in kinds

    with running_server(environment=environment) as url:
        with Session(engine) as db:
            interrupted = db.get(Trial, trial.id)
        assert (interrupted.outcome, interrupted.outcome_reason) == ("interrupted", SERVER_RESTARTED)
        assert _api(url, f"/api/p/{token}")["step"]["key"] == key, "the participant is at the same step"
        again = _api(url, f"/api/p/{token}/trial", {})
        with Session(engine) as db:
            second = db.get(Trial, again["trial"])
        assert (second.step_key, second.attempt, second.outcome) == (key, 2, "running")
    engine.dispose()
