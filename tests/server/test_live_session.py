"""A live session runs in its own process: input goes there, state comes back, and a
session whose process ends is noticed and reported, never mistaken for a running one.

The machine these run on is shared and often loaded: the tests wait for effects (a
state seen, a count reached, simulated time gone by) with a generous deadline, and
bound what the loop's definition bounds, rather than timing the test's own sleeps.
"""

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
from server.live.loop import MAX_LAG_S, RATE_WINDOW_S, SessionLoop
from server.live.session import LiveSession
from server.live.session_process import serve
from server.live.sessions import LiveSessions
from server.simprocess.messages import Ready
from tests.driving import angle_deg
from tests.waiting import until

EFFECT_TIMEOUT_S = 30.0
"""How long an effect may take to be seen on a loaded two-core machine (a second,
unloaded)."""


def _until(condition):
    return until(condition, timeout_s=EFFECT_TIMEOUT_S)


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


def _push_until(session, sample, condition):
    """Send a sample at 60 Hz until ``condition(state)`` holds; that state."""

    def pushed():
        session.put_input(sample, time.monotonic())
        time.sleep(1 / 60)
        return condition(state := session.state()) and state

    return _until(pushed)


def test_it_runs_in_a_process_of_its_own_in_real_time(settings):
    """Simulated time keeps to the wall clock, as the loop defines it: a tick runs only
    once it is due (never ahead), and the loop falls behind by at most MAX_LAG_S before
    it gives the time up and counts a slip. How often the load makes it slip is not
    asserted (benchmarks/live_sessions.py prints the real-time factor and the slips)."""
    dt = settings.control_dt_s
    created_s = time.monotonic()
    session = LiveSession("test-token", "banana", "png", settings, seed=1)
    seen = []  # (wall time since creation, state)

    def watched_past(t_s):
        seen.append((time.monotonic() - created_s, state := session.state()))
        return state["t"] >= t_s and state

    try:
        assert session.running
        assert session.pid != os.getpid()
        first = session.state()["t"]
        # Past a full rate window and the most the loop may lag: its rate counts ticks
        # that ran without a gap longer than MAX_LAG_S (else a slip).
        state = _until(lambda: watched_past(first + RATE_WINDOW_S + MAX_LAG_S + 0.5))
    finally:
        session.close("the test is over")
    assert all(s["t"] <= since_s + dt for since_s, s in seen), "never ahead of the wall clock"
    if state["slips"] == 0:
        # Its rate over its last second: with no slip, no two ticks were more than
        # MAX_LAG_S + dt apart, so the window spans at least RATE_WINDOW_S - MAX_LAG_S - dt,
        # and at either end the loop was behind by 0 to MAX_LAG_S.
        band = MAX_LAG_S / (RATE_WINDOW_S - MAX_LAG_S - dt)
        assert state["real_time_factor"] == pytest.approx(1.0, abs=band), "neither ahead nor behind"


def test_input_sent_to_the_process_drives_the_arm(session):
    start = np.array(session.state()["pinch_pos"])
    _push_until(
        session, JoystickSample(y=1.0), lambda s: np.linalg.norm(np.array(s["pinch_pos"]) - start) > 0.01
    )
    session.put_input(JoystickSample(buttons=frozenset({"mode"})), time.monotonic())
    session.put_input(JoystickSample(), time.monotonic())
    until(lambda: session.state()["mode_switches"] == 1)
    assert session.state()["mode"] == "rotation"


def test_reset_answers_with_the_new_trial(session, settings):
    first = _until(lambda: (s := session.state())["t"] > 1.0 and s)
    assert first["trial"] == 1
    asked_s = time.monotonic()
    state = session.reset(seed=4)
    assert state["trial"] == 2, "numbered: a page can tell a new trial from the same one"
    # Its clock starts again: it cannot have run longer than the wall clock since the
    # reset was asked (and the loop's lag, caught up), nor as long as the first trial.
    bound_s = time.monotonic() - asked_s + MAX_LAG_S + settings.control_dt_s
    assert state["t"] <= min(bound_s, first["t"])
    latest = session.state()
    assert latest["trial"] == 2, "and the handle's state is the new trial's"
    assert latest["t"] <= time.monotonic() - asked_s + MAX_LAG_S + settings.control_dt_s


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
    # The last input, told apart by its axes (sent until a tick is made from it, as a
    # sample that reaches the session later than the input timeout makes none): by then
    # every input before it has been taken, each press with it.
    last = JoystickSample(x=0.25)
    state = _push_until(session, last, lambda s: s["axes"] == [last.x, last.y, last.twist])
    assert state["mode"] == "rotation", "the press in the burst counted"
    assert state["mode_switches"] == 1, "once"


@pytest.mark.parametrize("system", ["cartesian", "png", "png-vel"])
def test_the_arm_is_still_within_0_3_s_of_the_last_input_message(settings, system):
    """Issue 8, item 9: when input stops (a page or its network gone), the pinch is
    still, below 2 mm/s, within 0.30 s of the last message, and stays so."""
    session = LiveSession("still", "banana", system, settings, seed=1)
    try:
        # Full speed forward (0.1 m/s) for a second, then nothing; watched all along,
        # until there are states for STILL_FOR_S of simulated time past the deadline.
        states, last_s = _drive_then_watch(session, JoystickSample(y=1.0), 1.0, _still_long_enough)
    finally:
        session.close("the test is over")
    deadline_t = last_s + _offset(states) + STILL_AFTER_S
    samples = [(t, pinch) for _, t, pinch in states]
    speeds = [(t0, np.linalg.norm(p1 - p0) / (t1 - t0)) for (t0, p0), (t1, p1) in itertools.pairwise(samples)]
    assert max(v for t0, v in speeds if t0 < last_s + _offset(states)) > 0.05, "it was moving"
    after = [v for t0, v in speeds if t0 >= deadline_t]
    assert len(after) >= STILL_STATES, "watched closely for a second after the deadline"
    assert max(after) < 0.002, f"{system}: still 0.30 s after the last message, and stays so"


STILL_AFTER_S = 0.30
"""Issue 8, item 9: the pinch is still this long after the last input message."""
STILL_FOR_S = 1.0
"""And stays so, watched this long past it [s, simulated] ..."""
STILL_STATES = 15
"""... in at least this many states (sent every 50 ms: 20 a second, unloaded)."""


def _offset(states):
    """The session's simulated time runs with the wall clock: t = wall + offset. A state
    is sent after its tick, so t - (wall time seen) <= offset; the largest is the
    freshest seen, and below it: a deadline it sets starts no later than it should.
    (Where the loop lags, its ticks' t is lower still: the pinch must stop sooner.)"""
    return max(t - seen_s for seen_s, t, _ in states)


def _still_long_enough(states, last_s):
    deadline_t = last_s + _offset(states) + STILL_AFTER_S
    after = [t for _, t, _ in states if t >= deadline_t]
    return len(after) > STILL_STATES and after[-1] >= deadline_t + STILL_FOR_S


def _drive_then_watch(session, sample, push_s, enough):
    """Send ``sample`` at 60 Hz for ``push_s`` and then nothing, while recording each
    new state (wall time seen [s], t [s], pinch (3,) [m]) until ``enough(states,
    last_s)``; the states and when the last input was sent (``last_s``, monotonic)."""
    states = []
    end_s = time.monotonic() + push_s
    next_s = last_s = time.monotonic()

    def watched():
        nonlocal next_s, last_s
        now = time.monotonic()
        if now < end_s and now >= next_s:
            session.put_input(sample, now)
            last_s, next_s = now, next_s + 1 / 60
        state = session.state()
        if not states or state["t"] != states[-1][1]:
            states.append((time.monotonic(), state["t"], np.array(state["pinch_pos"])))
        return now >= end_s and enough(states, last_s)

    until(watched, timeout_s=push_s + EFFECT_TIMEOUT_S, poll_s=0.001)
    return states, last_s


def _pointing_axis(state):
    """The tool's pointing axis z1 (3,) from the state's wxyz pinch quaternion."""
    w, x, y, z = state["pinch_quat"]
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def test_a_lost_connection_holds_a_position_controlled_rotation(settings):
    """In Point and Go's rotation mode a neutral stick turns the tool back to where
    the mode began; input that stops arriving must not: the tool stays turned."""
    session = LiveSession("hold", "rotation", "png", settings, seed=1)
    try:
        _push_until(session, JoystickSample(buttons=frozenset({"mode"})), lambda s: s["mode"] == "rotation")
        home = _pointing_axis(_push_until(session, JoystickSample(), lambda s: not s["buttons"]))
        # 0.6 x 45 = 27 degrees from home at most: pushed until past 20.
        _push_until(session, JoystickSample(y=0.6), lambda s: angle_deg(_pointing_axis(s), home) > 20.0)
        # Nothing arrives: once the session says so, it commands no motion ...
        cut = _until(lambda: (s := session.state())["input_stale"] and s)
        # ... and a second of simulated time later, the tool has not turned back.
        held = _until(lambda: (s := session.state())["t"] >= cut["t"] + 1.0 and s)
    finally:
        session.close("the test is over")
    assert held["mode"] == "rotation"
    assert angle_deg(_pointing_axis(cut), home) > 20.0, "it had turned"
    # 2 degrees allow for the stop: the tick before the state, then 0.6 rad/s braked at
    # 18 rad/s^2 (0.6 degrees); turned back home, it would be 20 degrees off.
    assert angle_deg(_pointing_axis(held), _pointing_axis(cut)) < 2.0, "and stays turned"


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
