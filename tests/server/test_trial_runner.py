"""Study trials at run time, on a real database and real live sessions (no viewer):
started, driven, ended by the time limit or by success, interrupted when their
session's process dies or their page stays away, and blind on the page's socket."""

import contextlib
import json
import os
import signal
import threading
import time

import numpy as np
import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlmodel import Session, col, select
from starlette.websockets import WebSocketDisconnect

from controllers import SYSTEM_NAMES, JoystickSample
from server.instances.registry import InstanceRegistry
from server.live.errors import SESSION_CRASHED, SessionError
from server.live.sessions import LiveSessions
from server.settings import Settings
from server.trials import runner as runner_module
from server.trials.recorder import Recorder
from server.trials.runner import (
    ABANDONED,
    SERVER_RESTARTED,
    SERVER_STOPPED,
    TRIAL_CLOSINGS,
    TrialRunner,
    page_away,
    session_ended,
    view_not_shown,
)
from server.webapp.app import TRIAL_WATCH_PERIOD_S, create_app
from server.webapp.routes.input_socket import CLOSE_TRIAL_OVER, NO_RESTART
from study.metrics import trial_metrics
from study.participants.enrolment import create_study
from study.participants.progress import complete_step, current_step, participant_by_token, start_trial
from study.protocol.presets import Preset, StudySettings, SystemSpec, TaskSpec
from study.storage.database import DatabaseError
from study.storage.tables import Participant, TickBatch, Trial, TrialEvent
from study.ticklog import records_of
from tests.lab import LAB_CONTACT
from tests.server.sockets import close_of, next_message
from tests.server.test_error_pages import SANDBOX_CHROME
from tests.waiting import until

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

CONTROL_DT_S = 0.01
TOWARD_RED = {"x": -0.38, "y": -0.28}
"""A steady tilt that points the laser of the rotation scene at its red target (Point
and Go's rotation is position control: the tilt sets the pointing direction, which
is the same whatever the start roll of joint 7). Found by a sweep of `drive` runs:
the dot rests 1 mm from the target's centre; the target is 30 mm in radius."""
TRIAL_END_S = 20.0
"""Longest wait for a trial of a few simulated seconds to be over and stored [s]
(sessions start in a second, the first in up to a few on a loaded machine)."""
GRACE_S = 2.0


FIRST_STEPS = (("welcome", {}), ("consent", {"consent": True}), ("about-you", {}), ("joystick", {}))
"""What a participant answers before a study's first block."""


def _preset(*, time_limit_s=300.0, tutorial=False, modes=("rotation",)):
    """One system (Point and Go, in rotation mode only unless asked), the rotation
    scene's red target, two recorded trials; before them the system's tutorial if asked."""
    return Preset(
        name="runner-test",
        version="1.0",
        title="Trials at run time",
        systems=[SystemSpec(name="png", modes=list(modes))],
        tasks=[TaskSpec(scene="rotation", trial_options=[{"target": "red"}, {"target": "red"}])],
        tutorial=tutorial,
        practice_trials=0,
        recorded_trials=2,
        settings=StudySettings(trial_time_limit_s=time_limit_s, pause_threshold_s=0.1),
    )


def _participant(engine, **preset):
    """The link token of a participant who is at the study's first trial step."""
    with Session(engine) as db:
        _, (participant,) = create_study(
            db, _preset(**preset), 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=11
        )
        for key, body in FIRST_STEPS:
            complete_step(db, participant, key, body)
        return participant.token


def _step(engine, token):
    with Session(engine) as db:
        return current_step(db, participant_by_token(db, token)).key


def _trial(engine, trial_id):
    with Session(engine) as db:
        return db.get(Trial, trial_id)


def _trials(engine, token):
    with Session(engine) as db:
        participant = participant_by_token(db, token)
        query = select(Trial).where(col(Trial.participant_id) == participant.id).order_by(col(Trial.id))
        return list(db.exec(query))


def _events(engine, trial_id):
    with Session(engine) as db:
        rows = db.exec(select(TrialEvent).where(col(TrialEvent.trial_id) == trial_id).order_by(TrialEvent.id))
        return [(event.kind, event.tick) for event in rows]


def _records(engine, trial_id):
    """The trial's log as stored, checked whole (no batch missing)."""
    with Session(engine) as db:
        return records_of(db.exec(select(TickBatch).where(col(TickBatch.trial_id) == trial_id)))


def _ended(engine, trial_id):
    return until(
        lambda: (trial := _trial(engine, trial_id)).outcome != "running" and trial, timeout_s=TRIAL_END_S
    )


@contextlib.contextmanager
def _stick(session, x=0.0, y=0.0, twist=0.0):
    """A hand on the stick: the sample goes to the session every 20 ms (a page sends at
    about 60 Hz) until the block ends or the session does."""
    sample = JoystickSample(x=x, y=y, twist=twist, buttons=frozenset())
    done = threading.Event()

    def hold():
        while not done.wait(0.02):
            try:
                session.put_input(sample, time.monotonic())
            except SessionError:
                return

    holder = threading.Thread(target=hold, daemon=True)
    holder.start()
    try:
        yield
    finally:
        done.set()
        holder.join()


@pytest.fixture
def settings(database_url):
    return Settings(viewer=False, max_sessions=3, database_url=database_url, trial_reconnect_grace_s=GRACE_S)


@pytest.fixture
def runner(engine, settings):
    with running_trials(engine, settings) as trials:
        yield trials


@contextlib.contextmanager
def running_trials(engine, settings, key=b"the instances' shared key"):
    """A TrialRunner of a registered instance (``settings.instance``) over live sessions and
    a recorder of its own, all closed after."""
    here = InstanceRegistry(engine, settings.instance, key, expiry_s=settings.instance_expiry_s)
    here.register()
    sessions = LiveSessions(settings)
    recorder = Recorder(engine)
    trials = TrialRunner(sessions, engine, recorder, settings, here)
    try:
        yield trials
    finally:
        trials.close()
        recorder.close()
        sessions.close_all()
        here.close()


def _aim_at_red(engine, runner, **preset):
    """The first trial run with the stick held toward the red target until it ends:
    the participant's token, the trial's session, its stored row and its log."""
    token = _participant(engine, **preset)
    session = runner.start(token, "b1-trial-1")
    with _stick(session, **TOWARD_RED):
        trial = _ended(engine, session.trial.trial_id)
    return token, session, trial, _records(engine, trial.id)


def test_a_trial_at_its_time_limit_times_out_with_its_metrics_and_the_step_moves_on(engine, runner):
    token, session, trial, records = _aim_at_red(engine, runner, time_limit_s=1.5)
    assert trial.outcome == "timeout"
    assert [r["tick"] for r in records] == list(range(len(records))), "every tick, once, in order"
    assert trial.ticks == len(records)
    assert 1.5 <= records[-1]["t"] < 1.5 + CONTROL_DT_S, "the last tick is the one that reaches the limit"
    expected = trial_metrics(records, pause_threshold_s=0.1)
    assert trial.completion_time_s == pytest.approx(expected.completion_time_s)
    assert trial.completion_time_s == pytest.approx(records[-1]["t"] - records[0]["t"])
    assert trial.path_length_m == pytest.approx(expected.path_length_m)
    assert trial.first_target_entry_s == expected.first_target_entry_s, "the rotation task's first entry"
    assert [TOWARD_RED["x"], TOWARD_RED["y"], 0.0] in [r["axes"] for r in records], "the stick as taken"
    assert records[-1]["progress"]["dot_to_target_m"] < records[0]["progress"]["dot_to_target_m"]
    assert trial.time_in_mode_s == pytest.approx({"rotation": trial.completion_time_s})
    assert (trial.mode_switches, trial.pause_threshold_s) == (0, 0.1)
    assert trial.pauses == expected.pauses, "(a loaded machine's gaps in the input are pauses too)"
    events = _events(engine, trial.id)
    assert events[0] == ("start", 0)
    assert events[-1] == ("timeout", len(records) - 1)
    assert _step(engine, token) == "b1-trial-2"
    assert session.ended
    assert runner.stored_outcome(session.token) == "timeout"
    assert runner.live(token) is None


def test_a_trial_ends_at_its_first_success(engine, runner):
    token, _, trial, records = _aim_at_red(engine, runner)
    assert trial.outcome == "success"
    first_success = next(i for i, record in enumerate(records) if record["success"])
    assert first_success == len(records) - 1, "the trial's log ends at its first success"
    assert trial.completion_time_s == pytest.approx(records[-1]["t"])
    assert records[-1]["progress"]["dwell_s"] >= 1.0, "the dot dwelt a second on the target"
    assert ("success", first_success) in _events(engine, trial.id)
    assert _step(engine, token) == "b1-trial-2"


def test_starting_a_running_trial_again_returns_its_session(engine, runner):
    token = _participant(engine)
    first = runner.start(token, "b1-trial-1")
    assert runner.start(token, "b1-trial-1") is first
    assert runner.live(token) is first
    assert len(_trials(engine, token)) == 1


def test_a_killed_session_interrupts_its_trial_and_the_step_runs_again_as_attempt_2(engine, runner):
    token = _participant(engine)
    session = runner.start(token, "b1-trial-1")
    trial_id = session.trial.trial_id
    # A hand on the stick, held still: the task is not done before the kill, however long
    # the first ticks take to be stored on a loaded machine (pushed toward the target,
    # the trial once succeeded first).
    with _stick(session):
        until(lambda: len(_records(engine, trial_id)) >= 25, timeout_s=TRIAL_END_S)
        os.kill(session.pid, signal.SIGKILL)
        until(lambda: session.ended, timeout_s=10.0)
    runner.watch(lambda _token: True)
    trial = _ended(engine, trial_id)
    assert (trial.outcome, trial.outcome_reason) == ("interrupted", session_ended(SESSION_CRASHED))
    assert trial.ticks == len(_records(engine, trial_id)) >= 25, "what was recorded stays"
    assert _events(engine, trial_id)[-1][0] == "interrupted"
    assert _step(engine, token) == "b1-trial-1", "the step stays"
    again = runner.start(token, "b1-trial-1")
    second = _trial(engine, again.trial.trial_id)
    assert (second.step_key, second.attempt, second.outcome) == ("b1-trial-1", 2, "running")
    assert second.seed != trial.seed, "a new start pose: the participant has seen the first"


def test_a_start_after_the_session_died_unseen_interrupts_it_first(engine, runner):
    """The page asks again before the runner's watch has seen the dead process."""
    token = _participant(engine)
    session = runner.start(token, "b1-trial-1")
    os.kill(session.pid, signal.SIGKILL)
    until(lambda: session.ended, timeout_s=10.0)
    again = runner.start(token, "b1-trial-1")
    first, second = _trials(engine, token)
    assert (first.outcome, first.outcome_reason) == ("interrupted", session_ended(SESSION_CRASHED))
    assert (second.id, second.attempt) == (again.trial.trial_id, 2)


def test_a_page_away_longer_than_the_grace_interrupts_its_trial(engine, runner):
    token = _participant(engine)
    session = runner.start(token, "b1-trial-1")
    trial_id = session.trial.trial_id
    now = time.monotonic()
    runner.watch(lambda _token: True, now_s=now)  # a socket drives it
    runner.watch(lambda _token: False, now_s=now + 1.0)  # the page goes
    runner.watch(lambda _token: False, now_s=now + 1.0 + GRACE_S - 0.1)
    time.sleep(0.5)
    assert _trial(engine, trial_id).outcome == "running", "a reload within the grace finds its trial"
    assert runner.start(token, "b1-trial-1") is session
    runner.watch(lambda _token: False, now_s=now + 1.0 + GRACE_S + 0.1)
    trial = _ended(engine, trial_id)
    assert (trial.outcome, trial.outcome_reason) == ("interrupted", page_away(GRACE_S))
    until(lambda: session.ended)
    assert str(session.ended_error()) == TRIAL_CLOSINGS["interrupted"], "what a page still there is told"
    assert _step(engine, token) == "b1-trial-1"


def test_a_page_that_comes_back_within_the_grace_keeps_its_trial(engine, runner):
    token = _participant(engine)
    now = time.monotonic()  # the grace to connect runs from the session's start, later
    session = runner.start(token, "b1-trial-1")
    runner.watch(lambda _token: False, now_s=now + GRACE_S - 0.5)  # never connected yet
    runner.watch(lambda _token: True, now_s=now + GRACE_S - 0.1)  # it connects
    runner.watch(lambda _token: False, now_s=now + GRACE_S + 1.0)  # and goes again
    runner.watch(lambda _token: False, now_s=now + 2 * GRACE_S)  # less than the grace since
    time.sleep(0.5)
    assert _trial(engine, session.trial.trial_id).outcome == "running"


def test_a_trial_whose_view_never_draws_is_interrupted_after_the_view_timeout(engine, runner, settings):
    """Its page is there all along, but its view never draws and it sends no input: the
    trial's clock never starts, and the trial does not wait for ever."""
    token = _participant(engine)
    session = runner.start(token, "b1-trial-1")
    timeout_s = settings.trial_view_timeout_s
    runner.watch(lambda _: True, now_s=time.monotonic() + timeout_s - 1.0)
    time.sleep(0.3)
    assert _trial(engine, session.trial.trial_id).outcome == "running", "within the timeout it waits"
    assert session.state()["t"] == 0.0
    runner.watch(lambda _: True, now_s=time.monotonic() + timeout_s + 1.0)
    trial = _ended(engine, session.trial.trial_id)
    assert (trial.outcome, trial.outcome_reason) == ("interrupted", view_not_shown(timeout_s))
    assert _step(engine, token) == "b1-trial-1", "the step runs again"


def test_a_trial_whose_view_was_shown_is_not_cut_off_by_the_view_timeout(engine, runner, settings):
    token = _participant(engine)
    session = runner.start(token, "b1-trial-1")
    session.view_shown(time.monotonic())
    until(lambda: session.state()["started"])
    runner.watch(lambda _: True, now_s=time.monotonic() + settings.trial_view_timeout_s + 1.0)
    time.sleep(0.3)
    assert _trial(engine, session.trial.trial_id).outcome == "running"
    assert session.state()["t"] > 0.0


def test_a_tutorials_free_practice_has_no_limit_and_ends_abandoned(engine, runner):
    token = _participant(engine, tutorial=True)
    session = runner.start(token, "b1-tutorial")
    trial = _trial(engine, session.trial.trial_id)
    assert (trial.kind, trial.task, trial.settings["time_limit_s"]) == ("free", "practice", None)
    assert session.trial.time_limit_s is None
    with _stick(session, y=0.5):
        until(lambda: len(_records(engine, trial.id)) >= 50, timeout_s=TRIAL_END_S)
    runner.abandon(token)
    ended = _trial(engine, trial.id)
    assert (ended.outcome, ended.outcome_reason) == ("abandoned", ABANDONED)
    assert ended.ticks == len(_records(engine, trial.id)) >= 50
    assert ended.path_length_m > 0.0
    assert str(session.ended_error()) == TRIAL_CLOSINGS["abandoned"]
    assert _step(engine, token) == "b1-tutorial", "the participant's Continue completes the step"


def test_trials_left_running_by_a_stopped_server_are_interrupted(engine, runner):
    token = _participant(engine)
    with Session(engine) as db:
        left = start_trial(db, participant_by_token(db, token), "b1-trial-1").id
    assert runner.interrupt_left_running() == 1
    trial = _trial(engine, left)
    assert (trial.outcome, trial.outcome_reason) == ("interrupted", SERVER_RESTARTED)
    session = runner.start(token, "b1-trial-1")
    assert _trial(engine, session.trial.trial_id).attempt == 2


def test_a_start_on_a_full_server_is_refused_and_counts_no_attempt(engine, runner, settings):
    """Walk finding 16: the refused start was stored as an interrupted attempt 1."""
    token = _participant(engine)
    full = [runner._sessions.create("rotation", "png") for _ in range(settings.max_sessions)]
    with pytest.raises(SessionError, match="in use"):
        runner.start(token, "b1-trial-1")
    assert _trials(engine, token) == []
    for session in full:
        runner._sessions.close(session.token)
    assert _trial(engine, runner.start(token, "b1-trial-1").trial.trial_id).attempt == 1


def test_a_session_that_cannot_start_leaves_no_trial_running(engine, runner, monkeypatch):
    token = _participant(engine)
    monkeypatch.setattr(runner, "_require_room", lambda: None)  # the last place taken meanwhile
    full = [runner._sessions.create("rotation", "png") for _ in range(runner._sessions.settings.max_sessions)]
    with pytest.raises(SessionError, match="in use"):
        runner.start(token, "b1-trial-1")
    (trial,) = _trials(engine, token)
    assert trial.outcome == "interrupted"
    assert "could not start" in trial.outcome_reason
    for session in full:
        runner._sessions.close(session.token)
    assert _trial(engine, runner.start(token, "b1-trial-1").trial.trial_id).attempt == 2


# ---- the page's socket: blind, and told when the trial is over ------------------------


@pytest.fixture
def client(settings):
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def _input(x=0.0, y=0.0):
    return json.dumps({"type": "input", "axes": [x, y, 0.0]})


def test_a_trials_socket_names_the_system_by_its_label_and_closes_once_the_end_is_stored(engine, client):
    token = _participant(engine, time_limit_s=1.0)
    session = client.app.state.trials.start(token, "b1-trial-1")
    texts = []
    with client.websocket_connect(f"/ws/sessions/{session.token}/input") as websocket:
        websocket.send_text(json.dumps({"type": "reset"}))
        refused = next_message(websocket, "error")
        assert refused["detail"] == NO_RESTART
        waiting = next_message(websocket, "hud")
        assert (waiting["started"], waiting["t"]) == (False, 0.0), "it waits for the page's view"
        websocket.send_text(json.dumps({"type": "view_shown"}))
        websocket.send_text(_input(**TOWARD_RED))
        try:
            while True:
                texts.append(websocket.receive_text())
        except WebSocketDisconnect as closed_by_server:
            closed = closed_by_server
    assert (closed.code, closed.reason) == (CLOSE_TRIAL_OVER, TRIAL_CLOSINGS["timeout"])
    assert _trial(engine, session.trial.trial_id).outcome == "timeout", "stored before the socket closed"
    assert _step(engine, token) == "b1-trial-2"
    huds = [json.loads(text) for text in texts]
    assert {hud["system"] for hud in huds} == {"System A"}
    assert {hud["time_limit_s"] for hud in huds} == {1.0}
    assert huds[-1]["t"] > 0.5, "the HUD came all along"
    last = huds[-1]  # the session's last state, sent before the close: how the trial ended
    assert (last["trial_over"], last["outcome"]) == (True, "timeout")
    assert last["t"] >= last["time_limit_s"]
    assert not any(name in text for text in texts for name in SYSTEM_NAMES), "no real name reaches the page"
    with client.websocket_connect(f"/ws/sessions/{session.token}/input") as late:
        again = close_of(late)
    assert (again.code, again.reason) == (closed.code, closed.reason), "a page back later is told the same"


def test_the_sandbox_api_does_not_know_a_trials_session(engine, database_url):
    """Running or ended: to the sandbox's API and pages it is no session (404), where an
    ended sandbox session is one that has ended (410)."""
    # No page comes to the trial: a grace long enough that the app ends it only when told.
    settings = Settings(
        viewer=False, max_sessions=3, database_url=database_url, trial_reconnect_grace_s=600.0
    )
    token = _participant(engine)
    with TestClient(create_app(settings)) as client:
        sessions = client.app.state.sessions
        sandbox = client.post("/api/sessions", json={"scene": "translation", "system": "png"}).json()["token"]
        session = client.app.state.trials.start(token, "b1-trial-1")
        with Session(engine) as db:
            participant = db.exec(select(Participant).where(col(Participant.token) == token)).one()
            assert participant.status == "active"
        assert _sandbox_answers(client, session.token) == [404] * 4
        sessions.get(session.token)  # it was running (else SessionEndedError)
        assert client.get(f"/api/sessions/{sandbox}/state").status_code == 200
        for ending in (session.token, sandbox):
            sessions.close(ending, "This session has ended.")  # as its process ending would
        assert _sandbox_answers(client, session.token) == [404] * 4
        assert _sandbox_answers(client, sandbox) == [410] * 4


def _sandbox_answers(client, token: str) -> list[int]:
    """The status codes of the sandbox's state, reset and close routes and live page for ``token``."""
    return [
        client.get(f"/api/sessions/{token}/state").status_code,
        client.post(f"/api/sessions/{token}/reset", json={}).status_code,
        client.delete(f"/api/sessions/{token}").status_code,
        client.get(f"/live/{token}").status_code,
    ]


def test_the_app_interrupts_a_trial_whose_page_left_for_longer_than_the_grace(engine, client):
    """The app's watch: a socket that drove and went, and no other for GRACE_S."""
    token = _participant(engine)
    session = client.app.state.trials.start(token, "b1-trial-1")
    with client.websocket_connect(f"/ws/sessions/{session.token}/input") as websocket:
        driving_until = time.monotonic() + 2 * TRIAL_WATCH_PERIOD_S  # the watch sees it drive
        while time.monotonic() < driving_until:
            websocket.send_text(_input())  # a stick at rest (toward red, it would succeed)
            next_message(websocket, "hud")
    left_at = time.monotonic()
    trial = _ended(engine, session.trial.trial_id)
    assert time.monotonic() - left_at > GRACE_S, "not before the grace is over"
    assert (trial.outcome, trial.outcome_reason) == ("interrupted", page_away(GRACE_S))


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)  # the runner's rule, not the database's
def test_a_page_that_is_there_but_sends_no_input_keeps_its_trial_past_the_grace_and_the_idle_timeout(
    engine, settings
):
    """Issue 18: a reopened page whose 3D view took a minute to load lost its trial. A
    page with its socket open is there while its view loads, sending nothing: the trial
    is not closed as idle, nor interrupted as away, and ends by its own rules. Its page
    gone, the grace counts from then."""
    grace_s, idle_s = 1.0, 0.5
    quiet = settings.model_copy(update={"session_idle_timeout_s": idle_s, "trial_reconnect_grace_s": grace_s})
    token = _participant(engine)
    with TestClient(create_app(quiet)) as client:
        session = client.app.state.trials.start(token, "b1-trial-1")
        with client.websocket_connect(f"/ws/sessions/{session.token}/input") as websocket:
            silent_until = time.monotonic() + grace_s + 2 * TRIAL_WATCH_PERIOD_S
            while time.monotonic() < silent_until:  # connected, listening to the HUD, sending nothing
                next_message(websocket, "hud")
            assert client.app.state.sessions.close_idle() == [], "a trial is never closed as idle"
            assert _trial(engine, session.trial.trial_id).outcome == "running"
        left_at = time.monotonic()
        trial = _ended(engine, session.trial.trial_id)
        assert time.monotonic() - left_at > grace_s, "away only once its socket closed"
        assert (trial.outcome, trial.outcome_reason) == ("interrupted", page_away(grace_s))
        pane = client.get(f"/viewer/{session.token}/")  # what the trial page's 3D pane shows now
    assert pane.status_code == 410
    assert TRIAL_CLOSINGS["interrupted"] in pane.text
    assert not SANDBOX_CHROME.search(pane.text), "no sandbox header, name or link in a trial's pane"


def test_a_server_that_stops_interrupts_its_running_trials(engine, settings):
    token = _participant(engine)
    with TestClient(create_app(settings)) as test_client:
        trial_id = test_client.app.state.trials.start(token, "b1-trial-1").trial.trial_id
        until(lambda: _records(engine, trial_id), timeout_s=TRIAL_END_S)
    trial = _trial(engine, trial_id)
    assert (trial.outcome, trial.outcome_reason) == ("interrupted", SERVER_STOPPED)
    assert trial.ticks == len(_records(engine, trial_id)) > 0, "its log is stored before the server goes"


def test_a_trial_its_session_reported_over_ends_so_though_cut_off_before_it_was_stored(
    engine, runner, monkeypatch
):
    """The page goes (or the session dies) between the session's end and its storing:
    the trial still ran to its end, and is stored as it ended."""
    monkeypatch.setattr(runner, "on_trial_end", lambda ended: None)  # the end is not stored yet
    token = _participant(engine, time_limit_s=1.0)
    session = runner.start(token, "b1-trial-1")
    with _stick(session, **TOWARD_RED):
        until(lambda: session.trial_ended, timeout_s=TRIAL_END_S)
    runner.watch(lambda _token: False, now_s=time.monotonic() + 2 * GRACE_S)
    trial = _ended(engine, session.trial.trial_id)
    assert (trial.outcome, trial.outcome_reason) == ("timeout", None)
    assert _step(engine, token) == "b1-trial-2"


def _steady_speed_m_s(records):
    """The pinch speed [m/s] over the last half of the ticks that took a full forward stick."""
    pushed = [i for i, record in enumerate(records) if i > 0 and record["axes"] == [0.0, 1.0, 0.0]]
    steady = pushed[len(pushed) // 2 :]
    positions = np.array([record["pinch_pos"] for record in records])  # (n, 3) base frame [m]
    steps_m = np.linalg.norm(positions[steady] - positions[np.subtract(steady, 1)], axis=1)
    return float(np.median(steps_m)) / CONTROL_DT_S


def test_the_participants_speed_scale_reaches_the_session(engine, runner):
    """The study's speed cap times the participant's speed scale is the speed the arm
    goes at full stick: half the scale, half the speed."""
    token = _participant(engine, time_limit_s=1.5, modes=["translation"])
    speeds = []
    for key, scale in (("b1-trial-1", 1.0), ("b1-trial-2", 0.5)):
        with Session(engine) as db:
            participant = participant_by_token(db, token)
            participant.speed_scale = scale
            db.add(participant)
            db.commit()
        session = runner.start(token, key)
        with _stick(session, y=1.0):
            trial = _ended(engine, session.trial.trial_id)
        assert trial.settings["linear_speed_m_s"] == pytest.approx(0.10 * scale)
        speeds.append(_steady_speed_m_s(_records(engine, trial.id)))
    assert speeds[0] == pytest.approx(0.10, rel=0.05), "the study's cap at full stick"
    assert speeds[1] == pytest.approx(0.05, rel=0.05)


def test_a_second_server_of_the_same_name_is_refused_and_cuts_no_trial(engine, settings):
    """Walk finding 19: a second server interrupted the first's running trials at its start.
    On SQLite one server holds the database; on PostgreSQL one instance holds its name
    (tests/server/test_instances.py runs two of different names)."""
    token = _participant(engine)
    refusal = "another pointandgo server runs on this SQLite" if engine.dialect.name == "sqlite" else "named"
    with TestClient(create_app(settings)) as first:
        trial_id = first.app.state.trials.start(token, "b1-trial-1").trial.trial_id
        with pytest.raises(DatabaseError, match=refusal), TestClient(create_app(settings)):
            pass
        assert _trial(engine, trial_id).outcome == "running"
    with TestClient(create_app(settings)):
        pass  # the first has stopped: the database is free again


def test_a_trial_whose_log_was_not_all_committed_in_time_is_stored_without_metrics(
    engine, runner, monkeypatch
):
    """The Recorder has not written the last batches when the end is stored (the database
    was locked longer than the end waits for it): metrics of the log's first part would
    pass for the whole trial's (a shorter completion time, no success), so none are stored."""
    monkeypatch.setattr(runner_module, "STORE_PATIENCE_S", 0.5)
    withheld = []
    put = runner._recorder.put
    monkeypatch.setattr(
        runner._recorder, "put", lambda batch: put(batch) if batch.seq < 2 else withheld.append(batch)
    )
    monkeypatch.setattr(runner._recorder, "flush", lambda timeout_s=5.0, trial_id=None: not withheld)
    _, _, trial, records = _aim_at_red(engine, runner, time_limit_s=1.5)
    assert withheld, "the last batches were not written when the end was stored"
    assert trial.outcome == "timeout"
    assert trial.ticks == len(records) < trial.ticks + sum(batch.n for batch in withheld)
    assert trial.completion_time_s is None
    assert trial.path_length_m is None


def test_a_trial_that_ends_while_its_log_waits_for_the_database_is_stored_whole_after(
    engine, runner, monkeypatch
):
    """The database answers again within the patience (an outage of a few seconds): the
    end waits for the recorder, and is stored with the whole log's metrics."""
    flush, asked = runner._recorder.flush, []

    def not_caught_up_twice(timeout_s: float = 5.0, trial_id: int | None = None) -> bool:
        asked.append(timeout_s)
        return len(asked) > 2 and flush(timeout_s, trial_id)

    monkeypatch.setattr(runner._recorder, "flush", not_caught_up_twice)
    _, _, trial, records = _aim_at_red(engine, runner, time_limit_s=1.5)
    assert len(asked) == 3, "the end asked the recorder again until it had caught up"
    assert trial.outcome == "timeout"
    assert trial.ticks == len(records) == round(trial.completion_time_s / 0.01) + 1
    assert trial.path_length_m is not None


def test_a_trial_whose_end_meets_the_database_away_is_stored_once_it_answers(engine, runner, monkeypatch):
    """The end's own statements fail while the database is away (twice, here): they are
    tried again, and the end is stored as the trial ended, with its metrics."""
    real, failures = runner_module.finish_trial, []

    def away_twice(*args, **kwargs):
        if len(failures) < 2:
            failures.append(1)
            raise sa.exc.OperationalError("UPDATE trial", {}, Exception("connection refused"))
        return real(*args, **kwargs)

    monkeypatch.setattr(runner_module, "finish_trial", away_twice)
    _, _, trial, records = _aim_at_red(engine, runner, time_limit_s=1.5)
    assert len(failures) == 2
    assert (trial.outcome, trial.ticks) == ("timeout", len(records))
    assert trial.path_length_m is not None


def test_a_trial_whose_session_reports_its_end_while_an_interruption_closes_it_ends_so(
    engine, runner, monkeypatch
):
    """The page's grace runs out as the trial reaches its time limit: the session's end
    arrives while the interruption closes the session. The trial ran to its end, and is
    stored as it ended (not interrupted, to run again)."""
    token = _participant(engine, time_limit_s=1.0)
    session = runner.start(token, "b1-trial-1")
    close = runner._sessions.close

    def close_after_the_end(session_token, reason):
        until(lambda: session.trial_ended, timeout_s=TRIAL_END_S)
        close(session_token, reason)

    monkeypatch.setattr(runner._sessions, "close", close_after_the_end)
    with _stick(session):
        runner.watch(lambda _token: False, now_s=time.monotonic() + 2 * GRACE_S)
        trial = _ended(engine, session.trial.trial_id)
    assert (trial.outcome, trial.outcome_reason) == ("timeout", None)
    assert trial.completion_time_s is not None
    assert _step(engine, token) == "b1-trial-2"
