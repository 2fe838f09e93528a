"""A live session runs in its own process: input goes there, state comes back, and a
session whose process ends is noticed and reported, never mistaken for a running one."""

import itertools
import multiprocessing
import os
import re
import signal
import threading
import time

import numpy as np
import pytest

from controllers import JoystickSample
from server.live import session as live_session
from server.live.errors import SessionEndedError, SessionRefusedError
from server.live.loop import SessionLoop
from server.live.session import STATE_PERIOD_S, LiveSession, Ready, serve
from server.live.sessions import LiveSessions
from tests.driving import angle_deg
from tests.waiting import until


@pytest.fixture
def session(settings):
    live = LiveSession("test-token", "banana", "png", settings, seed=1)
    yield live
    live.close("the test is over")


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
    assert session.state()["trial"] == 1
    state = session.reset(seed=4)
    assert state["t"] < 0.1
    assert state["trial"] == 2, "numbered: a page can tell a new trial from the same one"
    assert session.state()["t"] < 0.2


def test_names_the_registries_do_not_know_are_refused_with_the_valid_ones(settings):
    with pytest.raises(SessionRefusedError, match=r"valid scenes: .*banana"):
        LiveSession("t", "kitchen-sink", "png", settings)
    with pytest.raises(SessionRefusedError, match=r"valid systems: .*png"):
        LiveSession("t", "banana", "joystick-magic", settings)


def test_close_ends_the_process_by_itself_and_keeps_the_reason(session):
    session.close("This session was closed.")
    assert not session.running
    assert session.exit_code == 0, "it stopped when asked, it was not killed"
    with pytest.raises(SessionEndedError, match=re.escape("This session was closed.")):
        session.reset()
    assert str(session.ended_error()) == "This session was closed."


def test_a_crashed_session_is_reported_and_dropped(settings):
    sessions = LiveSessions(settings)
    crashed = sessions.create("rotation", "cartesian")
    healthy = sessions.create("rotation", "png")
    try:
        os.kill(crashed.pid, signal.SIGKILL)
        until(lambda: not crashed.running)
        with pytest.raises(SessionEndedError, match=re.escape("The simulation stopped unexpectedly.")):
            crashed.reset()
        with pytest.raises(SessionEndedError, match=re.escape("The simulation stopped unexpectedly.")):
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

    def flood():  # far more input than the pipe holds (about 270 messages)
        for _ in range(5000):
            session.put_input(JoystickSample(x=0.5), time.monotonic())
            outcomes.append("merged")

    sender = threading.Thread(target=flood)
    sender.start()
    sender.join(timeout=10)
    assert not sender.is_alive(), "putting input never blocks (the event loop calls it)"
    assert len(outcomes) == 5000, "nor fails: the input waits, merged, for the session"
    until(lambda: session.ended)
    with pytest.raises(SessionEndedError, match=re.escape("The simulation stopped responding.")):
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


def test_a_burst_of_input_is_merged_not_taken_for_a_hung_session(session):
    """A page that stalled and flushes sends a second of input at once: the session
    takes it as what it is, the latest stick and every press in it."""
    now = time.monotonic()
    for i in range(1000):  # within a few milliseconds; the pipe holds about 270 messages
        session.put_input(JoystickSample(x=-1.0), now + i * 1e-6)
    session.put_input(JoystickSample(buttons=frozenset({"mode"})), time.monotonic())  # pressed,
    session.put_input(JoystickSample(y=1.0), time.monotonic())  # released at once: still a press
    _push(session, JoystickSample(y=1.0), 0.3)
    assert session.responding
    assert not session.ended
    until(lambda: session.state()["mode_switches"] == 1)
    assert session.state()["mode"] == "rotation", "the press in the burst counted, once"
    time.sleep(2 * STATE_PERIOD_S)
    assert session.state()["mode_switches"] == 1


@pytest.mark.parametrize("system", ["cartesian", "png", "png-vel"])
def test_the_arm_is_still_within_0_3_s_of_the_last_input_message(settings, system):
    """Issue 8, item 9: when input stops (a page or its network gone), the pinch is
    still, below 2 mm/s, within 0.30 s of the last message, and stays so."""
    session = LiveSession("still", "banana", system, settings, seed=1)
    try:
        _push(session, JoystickSample(y=1.0), 1.0)  # full speed forward, 0.1 m/s
        last_s = time.monotonic()
        session.put_input(JoystickSample(y=1.0), last_s)
        states = _watch(session, seconds=1.3)
    finally:
        session.close("the test is over")
    # The session's simulated time runs with the wall clock: t = wall + offset. A state
    # is sent after its tick, so t - (wall time seen) <= offset; the largest is within
    # a few ms of it, and below it: the check below starts no later than it should.
    offset = max(t - seen_s for seen_s, t, _ in states)
    deadline_t = last_s + offset + 0.30
    samples = [(t, pinch) for _, t, pinch in states]
    speeds = [(t0, np.linalg.norm(p1 - p0) / (t1 - t0)) for (t0, p0), (t1, p1) in itertools.pairwise(samples)]
    assert max(v for t0, v in speeds if t0 < last_s + offset) > 0.05, "it was moving"
    after = [v for t0, v in speeds if t0 >= deadline_t]
    assert len(after) >= 15, "states every 50 ms for a second after the deadline"
    assert max(after) < 0.002, f"{system}: still 0.30 s after the last message, and stays so"


def _pointing_axis(state):
    """The tool's pointing axis z1 (3,) from the state's wxyz pinch quaternion."""
    w, x, y, z = state["pinch_quat"]
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def test_a_lost_connection_holds_a_position_controlled_rotation(settings):
    """In Point and Go's rotation mode a neutral stick turns the tool back to where
    the mode began; input that stops arriving must not: the tool stays turned."""
    session = LiveSession("hold", "rotation", "png", settings, seed=1)
    try:
        _push(session, JoystickSample(), 0.2)
        _push(session, JoystickSample(buttons=frozenset({"mode"})), 0.05)
        home = _pointing_axis(session.state())
        _push(session, JoystickSample(y=0.6), 1.5)  # 0.6 x 45 = 27 degrees from home
        time.sleep(0.05)
        cut = _pointing_axis(session.state())
        time.sleep(1.0)  # nothing arrives
        held = _pointing_axis(session.state())
    finally:
        session.close("the test is over")
    assert session.state()["mode"] == "rotation"
    assert angle_deg(cut, home) > 20.0, "it had turned"
    assert angle_deg(held, cut) < 2.0, "and stays turned: 2 degrees allow for the stop (0.04 s at 0.6 rad/s)"


def _watch(session, seconds):
    """Each new state while it comes: (wall time it was seen [s], t [s], pinch (3,) [m])."""
    seen, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        state = session.state()
        if not seen or state["t"] != seen[-1][1]:
            seen.append((time.monotonic(), state["t"], np.array(state["pinch_pos"])))
        time.sleep(0.001)
    return seen


def test_sessions_closed_with_a_reason_keep_it(settings):
    sessions = LiveSessions(settings)
    session = sessions.create("rotation", "png")
    sessions.close(session.token, "This trial is over.")
    assert len(sessions) == 0, "it no longer counts against max_sessions"
    with pytest.raises(SessionEndedError, match=re.escape("This trial is over.")):
        sessions.get(session.token)


@pytest.mark.filterwarnings("error::pytest.PytestUnhandledThreadExceptionWarning")
def test_closing_ends_the_reader_quietly(settings):
    """The reader is in recv() when the session closes: it sees the pipe's end and stops,
    and only then is our end of the pipe closed (closed under it, recv failed with a
    TypeError in about one close in twenty)."""
    for _ in range(8):
        session = LiveSession("closing", "rotation", "png", settings)
        session.close("This session was closed.")
        assert not session._reader.is_alive()
