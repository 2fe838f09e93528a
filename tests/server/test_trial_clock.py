"""A study trial's clock starts when the participant can see the scene: at its page's
report that the 3D view has drawn (or its first input), not when its session starts.
Until then the arm stands at its start pose, no time passes and nothing but the start is
recorded; a second report (a reloaded page) does not start the clock again. Real live
sessions, in their own processes (no viewer)."""

import time

import pytest

from controllers import JoystickSample
from server.live.session import LiveSession
from server.live.trial_log import TrialSpec
from tests.ticks import Collected
from tests.waiting import until

WAIT_S = 1.2
"""How long the trial's view takes to be shown here: longer than its time limit, so a
clock that started with the session would have timed the trial out meanwhile."""
TIME_LIMIT_S = 1.0


@pytest.fixture
def trial(settings):
    """A banana trial with a time limit shorter than WAIT_S, and its log."""
    log = Collected()
    spec = TrialSpec(1, seed=2, noise=True, time_limit_s=TIME_LIMIT_S)
    session = LiveSession("clock", "banana", "png", settings, trial=spec, listener=log)
    yield session, log
    session.close("the test is over")


def test_a_trial_not_yet_shown_stands_at_its_start_and_runs_from_0_once_shown(trial):
    session, log = trial
    start_pinch = session.state()["pinch_pos"]
    opened = time.monotonic()
    while time.monotonic() - opened < WAIT_S:
        state = session.state()
        assert (state["t"], state["started"], state["trial_over"]) == (0.0, False, False)
        assert state["real_time_factor"] is None, "not measured while no tick runs: not slow"
        time.sleep(0.1)
    assert [r["tick"] for r in log.records()] == [0], "nothing is recorded past the start"
    assert state["pinch_pos"] == start_pinch, "the arm stands at its start pose"

    shown_at = time.monotonic()
    session.view_shown(shown_at)
    until(lambda: log.ended is not None, timeout_s=10.0)
    ran_s = time.monotonic() - shown_at
    records = log.records()
    assert [r["tick"] for r in records] == list(range(log.ended.ticks)), "every tick from 0, once, in order"
    assert log.ended.outcome == "timeout"
    assert records[-1]["t"] == pytest.approx(TIME_LIMIT_S), "the limit counts from the view's first showing"
    assert ran_s >= TIME_LIMIT_S * 0.9, "in real time from the report on"
    (shown,) = log.events("view_shown")
    assert (shown["tick"], shown["t"], shown["detail"]["by"]) == (0, 0.0, "view")
    assert WAIT_S <= shown["detail"]["wait_s"] < WAIT_S + 2.0, "the wall-clock wait from the session's start"


def test_a_second_report_of_the_view_does_not_start_the_clock_again(trial):
    session, log = trial
    session.view_shown(time.monotonic())
    t_before = until(lambda: (t := session.state()["t"]) > 0.4 and t, timeout_s=10.0)
    session.view_shown(time.monotonic())  # the page reloaded: its new view has drawn
    time.sleep(0.2)
    assert session.state()["t"] > t_before, "the clock goes on"
    until(lambda: log.ended is not None, timeout_s=10.0)
    records = log.records()
    assert [r["tick"] for r in records] == list(range(log.ended.ticks))
    assert records[-1]["t"] == pytest.approx(TIME_LIMIT_S)
    assert len(log.events("view_shown")) == 1, "the first showing only"


def test_a_client_without_a_view_starts_the_clock_with_its_first_input(trial):
    session, log = trial
    time.sleep(0.3)
    assert session.state()["t"] == 0.0
    sent = time.monotonic()
    session.put_input(JoystickSample(y=0.5), sent)
    until(lambda: session.state()["t"] > 0.0, timeout_s=5.0)
    until(lambda: log.events("view_shown"), timeout_s=5.0)
    (shown,) = log.events("view_shown")
    assert shown["detail"]["by"] == "input"
    assert shown["detail"]["wait_s"] >= 0.3
    records = until(lambda: (r := log.records()) and len(r) > 1 and r, timeout_s=5.0)
    assert records[1]["axes"] == [0.0, 0.5, 0.0], "the first tick takes the input that started it"
