"""A live session runs in its own process: input goes there, state comes back, and a
session whose process ends is noticed and reported, never mistaken for a running one."""

import multiprocessing
import os
import signal
import threading
import time

import numpy as np
import pytest

from controllers import JoystickSample
from server import live_session
from server.errors import SessionEndedError, SessionRefusedError
from server.live_session import STATE_PERIOD_S, LiveSession, Ready, serve
from server.live_sessions import LiveSessions
from server.session_loop import SessionLoop
from tests.waiting import until


@pytest.fixture
def session(settings):
    live = LiveSession("test-token", "banana", "png", settings, seed=1)
    yield live
    live.close()


def _push(session, sample, seconds):
    """Send a sample at 60 Hz for a while (the browser's rate)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        session.put_input(sample, time.monotonic())
        time.sleep(1 / 60)


def test_it_runs_in_a_process_of_its_own_in_real_time(session):
    assert session.running
    assert session.pid != os.getpid()
    first = session.state()["t"]
    time.sleep(0.5)
    state = session.state()
    assert state["t"] - first == pytest.approx(0.5, abs=0.1), "the state keeps coming, in real time"
    assert state["real_time_factor"] == pytest.approx(1.0, abs=0.05)


def test_input_sent_to_the_process_drives_the_arm(session):
    start = np.array(session.state()["pinch_pos"])
    _push(session, JoystickSample(y=1.0), 0.4)
    time.sleep(2 * STATE_PERIOD_S)
    assert np.linalg.norm(np.array(session.state()["pinch_pos"]) - start) > 0.01
    session.put_input(JoystickSample(buttons=frozenset({"mode"})), time.monotonic())
    session.put_input(JoystickSample(), time.monotonic())
    until(lambda: session.state()["mode_switches"] == 1)
    assert session.state()["mode"] == "rotation"


def test_reset_answers_with_the_new_trial(session):
    time.sleep(0.3)
    assert session.state()["t"] > 0.2
    state = session.reset(seed=4)
    assert state["t"] < 0.1
    assert session.state()["t"] < 0.2


def test_names_the_registries_do_not_know_are_refused_with_the_valid_ones(settings):
    with pytest.raises(SessionRefusedError, match=r"valid scenes: .*banana"):
        LiveSession("t", "kitchen-sink", "png", settings)
    with pytest.raises(SessionRefusedError, match=r"valid systems: .*png"):
        LiveSession("t", "banana", "joystick-magic", settings)


def test_close_ends_the_process_by_itself(session):
    session.close()
    assert not session.running
    assert session.exit_code == 0, "it stopped when asked, it was not killed"
    with pytest.raises(SessionEndedError):
        session.put_input(JoystickSample(y=1.0), time.monotonic())


def test_a_crashed_session_is_reported_and_dropped(settings):
    sessions = LiveSessions(settings)
    crashed = sessions.create("rotation", "cartesian")
    healthy = sessions.create("rotation", "png")
    try:
        os.kill(crashed.pid, signal.SIGKILL)
        until(lambda: not crashed.running)
        with pytest.raises(SessionEndedError, match="exit code -9"):
            crashed.reset()
        with pytest.raises(SessionEndedError, match="exit code -9"):
            sessions.get(crashed.token)
        assert len(sessions) == 1, "it is dropped"
        assert sessions.get(healthy.token).running, "and took no other session with it"
        healthy.reset()
    finally:
        sessions.close_all()


def test_a_hung_session_never_blocks_the_server_and_is_stopped(settings, monkeypatch):
    monkeypatch.setattr(live_session, "SILENCE_TIMEOUT_S", 0.5)
    sessions = LiveSessions(settings)
    session = sessions.create("rotation", "png")
    os.kill(session.pid, signal.SIGSTOP)  # alive, but takes nothing and says nothing
    outcomes = []

    def flood():  # far more input than the pipe and the backlog hold
        for _ in range(5000):
            try:
                session.put_input(JoystickSample(x=0.5), time.monotonic())
                outcomes.append("queued")
            except SessionEndedError as error:
                outcomes.append(str(error))

    sender = threading.Thread(target=flood)
    sender.start()
    sender.join(timeout=10)
    assert not sender.is_alive(), "putting input never blocks (the event loop calls it)"
    assert "the live session is not responding" in outcomes
    until(lambda: session.ended)
    with pytest.raises(SessionEndedError, match="sent nothing"):
        sessions.get(session.token)
    assert len(sessions) == 0
    assert session.exit_code == -signal.SIGKILL, "stopped for good"


def test_sessions_whose_process_ended_are_reaped(settings):
    sessions = LiveSessions(settings)
    session = sessions.create("rotation", "png")
    os.kill(session.pid, signal.SIGKILL)
    until(lambda: not session.running)
    assert sessions.close_idle() == [session.token]
    assert len(sessions) == 0


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_a_session_whose_control_loop_fails_ends_its_process(settings, monkeypatch):
    """The session's end of the pipe, run here: when the control thread dies, it does not
    go on answering as if it ran."""

    def broken_tick(self, now):
        raise RuntimeError("a broken control step")

    monkeypatch.setattr(SessionLoop, "_tick", broken_tick)
    ours, theirs = multiprocessing.Pipe()
    with pytest.raises(SystemExit, match="control loop has stopped"):
        serve(theirs, "rotation", "png", settings)
    assert isinstance(ours.recv(), Ready), "it had started"
