"""A recorded trial played back: re-simulated from its seed and logged joystick samples in
a process of its own; its frames walk the logged pinch path; play, pause, seek and
speed do what they say; controls it does not take change nothing."""

import math
import threading
import time
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from controllers import JoystickSample, system_identity
from server.live.cues import CueFinder
from server.live.session import LiveSession
from server.live.trial_log import TrialSpec
from server.live.viewer import frame_of
from server.playback.clock import MAX_SPEED, MIN_SPEED, PlaybackInputError, PlayClock
from server.playback.process import Playback, PlaybackError
from server.playback.registry import Playbacks, PlaybacksFullError
from server.playback.resimulation import Resimulation, StoredBatch
from server.replay import ReplaySpec
from server.settings import Settings
from study.ticklog import encode_batch
from tests.waiting import until

REPLAY_TOLERANCE_M = 1e-3
"""The issue's bound: the replay's pinch path within 1 mm of the log at every tick."""
TIME_LIMIT_S = 3.0
CONTROL_DT_S = 0.01
CONTROL = {"linear_speed_m_s": 0.08, "alpha_rad": math.radians(40.0)}


class Collected:
    """A TrialListener that keeps the batches as the database would store them."""

    def __init__(self):
        self.batches, self.ended = [], None

    def on_ticks(self, batch):
        self.batches.append(StoredBatch(batch.seq, batch.first_tick, batch.n, batch.t_last, batch.blob))

    def on_trial_end(self, ended):
        self.ended = ended


def _drive(session, stop):
    """A participant at 60 Hz: the stick in several directions, a mode switch, the
    gripper closed, and a gap with nobody at the stick."""
    start = time.monotonic()
    while not stop.is_set():
        now = time.monotonic() - start
        if now < 0.8:
            sample = JoystickSample(x=0.4, y=0.7)
        elif now < 0.85:
            sample = JoystickSample(buttons=frozenset({"mode"}))
        elif now < 1.6:
            sample = JoystickSample(x=-0.5, y=0.3, twist=0.4)
        elif now < 1.9:
            sample = None  # nobody at the stick
        elif now < 1.95:
            sample = JoystickSample(buttons=frozenset({"mode", "close"}))
        else:
            sample = JoystickSample(x=0.6 * math.sin(7 * now), y=-0.5, twist=-0.2)
        if sample is not None:
            session.put_input(sample, time.monotonic())
        time.sleep(1 / 60)


@pytest.fixture(scope="module")
def recorded():
    """A live trial (banana, png, seed 4, a 3 s limit), run in real time with varied
    input: its spec and its stored batches."""
    listener, stop = Collected(), threading.Event()
    trial = TrialSpec(trial_id=1, seed=4, noise=True, time_limit_s=TIME_LIMIT_S)
    session = LiveSession(
        "playback", "banana", "png", Settings(viewer=False), control=CONTROL, trial=trial, listener=listener
    )
    driver = threading.Thread(target=_drive, args=(session, stop))
    try:
        driver.start()
        until(lambda: listener.ended is not None, timeout_s=TIME_LIMIT_S + 15)
    finally:
        stop.set()
        driver.join()
        session.close("the test is over")
    identity = system_identity("png", "banana")  # what the trial's row records
    spec = ReplaySpec("banana", "png", seed=4, noise=True, control=CONTROL, identity=identity)
    return spec, listener.batches


def _logged_pinch(batches):
    from study.ticklog import decode_batch

    return np.array([r["pinch_pos"] for b in batches for r in decode_batch(b.data)])


def _pinch_of_frame(model, frame, site):
    """The pinch point as the view shows it: the site on its body's pose in the frame."""
    body = model.site_bodyid[site]
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, frame.wxyzs[body])
    return frame.positions[body] + rotation.reshape(3, 3) @ model.site_pos[site]


def test_every_frame_of_the_playback_puts_the_pinch_where_the_log_has_it(recorded):
    spec, batches = recorded
    run = Resimulation(spec, batches)
    while run.advance():
        pass
    logged = _logged_pinch(batches)
    assert run.done == run.ticks == len(logged) == round(TIME_LIMIT_S / CONTROL_DT_S) + 1
    data = mujoco.MjData(run.model)
    site = run.teleop.scene.robot.pinch_site
    shown = []
    finder = CueFinder(run.model)
    for tick in range(run.ticks):
        frame = frame_of(data, run.show(tick, data), finder)
        shown.append(_pinch_of_frame(run.model, frame, site))
    errors_m = np.linalg.norm(np.array(shown) - logged, axis=1)
    assert errors_m.max() <= REPLAY_TOLERANCE_M
    assert run.max_error_m <= REPLAY_TOLERANCE_M
    assert np.linalg.norm(np.diff(logged, axis=0), axis=1).sum() > 0.05, "the arm went somewhere"


def test_the_log_the_playback_shows_beside_the_view_is_the_logs(recorded):
    spec, batches = recorded
    run = Resimulation(spec, batches)
    while run.advance():
        pass
    from study.ticklog import decode_batch

    records = [r for b in batches for r in decode_batch(b.data)]
    for tick in (0, 50, 90, 170, 200, run.ticks - 1):
        logged, record = run.logged(tick), records[tick]
        assert list(logged.axes) == record["axes"]
        assert list(logged.buttons) == record["buttons"]
        assert (logged.present, logged.mode) == (record["present"], record["mode"])
    assert {run.logged(k).mode for k in range(run.ticks)} == {"translation", "rotation"}
    assert not all(run.logged(k).present for k in range(run.ticks)), "the gap is shown as nobody at the stick"


def test_a_made_up_log_is_not_followed_and_the_agreement_says_so(recorded):
    """The agreement figure has teeth: a log whose pinch path was made up (a demo
    study's) is centimetres away from its re-simulation."""
    spec, batches = recorded
    from study.ticklog import decode_batch

    records = [r for b in batches for r in decode_batch(b.data)]
    for k, record in enumerate(records):
        record["pinch_pos"] = [0.4 + 0.001 * k, 0.1, 0.3]
    made_up = [StoredBatch(0, 0, len(records), records[-1]["t"], encode_batch(records))]
    run = Resimulation(spec, made_up)
    while run.advance():
        pass
    assert run.max_error_m > 10 * REPLAY_TOLERANCE_M


# ---- the playhead ------------------------------------------------------------------


def test_playing_moves_the_playhead_at_its_speed_and_pausing_holds_it():
    clock = PlayClock(ticks=1001, control_dt_s=CONTROL_DT_S)
    clock.play()
    clock.advance(0.5, done=1001)
    assert clock.t_s == pytest.approx(0.5)
    clock.set_speed(4.0)
    clock.advance(0.5, done=1001)
    assert clock.t_s == pytest.approx(2.5)
    clock.set_speed(0.25)
    clock.advance(1.0, done=1001)
    assert clock.t_s == pytest.approx(2.75)
    clock.pause()
    clock.advance(3.0, done=1001)
    assert clock.t_s == pytest.approx(2.75)
    assert clock.target_tick == 275


def test_the_playhead_never_passes_what_is_resimulated_and_waits_there():
    clock = PlayClock(ticks=1001, control_dt_s=CONTROL_DT_S)
    clock.play()
    clock.advance(5.0, done=101)
    assert clock.target_tick == 100, "it waits at the last tick done"
    assert clock.playing
    clock.advance(0.5, done=301)
    assert clock.target_tick == 150


def test_a_seek_is_taken_at_once_and_beyond_what_is_done_shows_the_last_tick_done():
    clock = PlayClock(ticks=1001, control_dt_s=CONTROL_DT_S)
    clock.seek(4.2)
    assert clock.target_tick == 420
    assert clock.shown_tick(done=1001) == 420
    clock.seek(8.0)
    assert clock.waiting(done=500)
    assert clock.shown_tick(done=500) == 499
    assert not clock.waiting(done=801)
    assert clock.shown_tick(done=801) == 800


def test_playing_stops_at_the_end_and_plays_again_from_the_start():
    clock = PlayClock(ticks=201, control_dt_s=CONTROL_DT_S)
    clock.play()
    clock.advance(10.0, done=201)
    assert not clock.playing
    assert clock.target_tick == 200
    clock.play()
    assert clock.playing
    assert clock.t_s == 0.0


@pytest.mark.parametrize("speed", [0.0, MIN_SPEED / 2, MAX_SPEED * 1.01, math.inf, math.nan])
def test_a_speed_out_of_range_is_refused_and_changes_nothing(speed):
    clock = PlayClock(ticks=201, control_dt_s=CONTROL_DT_S, speed=2.0)
    with pytest.raises(PlaybackInputError, match="times real time"):
        clock.set_speed(speed)
    assert clock.speed == 2.0


@pytest.mark.parametrize("t_s", [-0.01, 2.5, math.nan, math.inf])
def test_a_seek_outside_the_trial_is_refused_and_changes_nothing(t_s):
    clock = PlayClock(ticks=201, control_dt_s=CONTROL_DT_S, t_s=1.0)
    with pytest.raises(PlaybackInputError, match="a seek goes to"):
        clock.seek(t_s)
    assert clock.t_s == 1.0


# ---- the playback's process --------------------------------------------------------


@pytest.fixture
def playback(recorded):
    spec, batches = recorded
    started = Playback("test", 1, spec, batches, viewer=False, display_hz=60.0)
    yield started
    started.close()


def test_a_playback_resimulates_the_whole_trial_in_its_own_process_within_the_bound(playback, recorded):
    state = playback.state()
    assert (state["tick"], state["playing"], state["speed"]) == (0, False, 1.0)
    assert state["duration_s"] == pytest.approx(TIME_LIMIT_S)
    state = until(lambda: (s := playback.state())["finished"] and s, timeout_s=20)
    assert state["simulated"] == state["ticks"] == round(TIME_LIMIT_S / CONTROL_DT_S) + 1
    assert state["max_error_m"] <= REPLAY_TOLERANCE_M
    assert state["failed"] is None


def test_seek_pause_and_speed_do_what_they_say(playback):
    until(lambda: playback.state()["finished"], timeout_s=20)
    state = playback.control("seek", 1.23)
    assert (state["tick"], state["t_s"], state["playing"]) == (123, pytest.approx(1.23), False)
    assert state["logged"]["tick"] == 123
    state = playback.control("speed", 2.0)
    assert state["speed"] == 2.0
    started_s = time.monotonic()
    playback.control("play")
    time.sleep(0.5)
    state = playback.control("pause")
    elapsed_s = time.monotonic() - started_s
    played_s = state["t_s"] - 1.23
    tick_s = 0.01  # the state shows the last tick at or before the playhead
    assert 2.0 * 0.5 - tick_s <= played_s <= 2.0 * elapsed_s, "twice the wall time between the two"
    time.sleep(0.3)
    assert playback.state()["t_s"] == state["t_s"], "paused, it holds"


@pytest.mark.parametrize(
    ("action", "value", "message"),
    [
        ("seek", -1.0, "a seek goes to"),
        ("seek", 99.0, "a seek goes to"),
        ("speed", 8.0, "times real time"),
        ("rewind", None, "unknown control"),
        ("seek", None, "unknown control"),
    ],
)
def test_a_control_the_playback_does_not_take_is_refused_and_changes_nothing(
    playback, action, value, message
):
    until(lambda: playback.state()["finished"], timeout_s=20)  # the tick shown no longer grows
    before = playback.control("seek", 0.5)
    with pytest.raises(PlaybackInputError, match=message):
        playback.control(action, value)
    after = playback.state()
    fields = ("tick", "target_s", "speed", "playing")
    assert [after[f] for f in fields] == [before[f] for f in fields]


def test_a_log_that_is_not_whole_is_refused_at_the_start(recorded):
    spec, batches = recorded
    with pytest.raises(PlaybackError, match="not whole"):
        Playback("gap", 1, spec, [batches[0], batches[2]], viewer=False, display_hz=60.0)


# ---- the server's playbacks --------------------------------------------------------


def test_playbacks_are_capped_reused_by_their_experimenter_and_closed_when_idle(recorded):
    spec, batches = recorded
    playbacks = Playbacks(idle_timeout_s=60.0, viewer=False, display_hz=60.0, most=1, instance="test")
    try:
        first = playbacks.open(1, 7, spec, batches)
        assert playbacks.open(1, 7, spec, batches) is first, "the experimenter's open playback"
        with pytest.raises(PlaybacksFullError, match="replays this server runs"):
            playbacks.open(2, 7, spec, batches)
        assert playbacks.close_idle(now_s=time.monotonic() + 30) == []
        assert playbacks.close_idle(now_s=time.monotonic() + 61) == [first.token]
        assert first.ended
        with pytest.raises(PlaybackError):
            playbacks.get(first.token)
        second = playbacks.open(2, 7, spec, batches)
        assert second.token != first.token
    finally:
        playbacks.close_all()
    assert len(playbacks) == 0


def test_a_playback_whose_process_has_ended_is_started_again(recorded):
    spec, batches = recorded
    playbacks = Playbacks(idle_timeout_s=60.0, viewer=False, display_hz=60.0, most=1, instance="test")
    try:
        first = playbacks.open(1, 7, spec, batches)
        first._process.kill()
        until(lambda: first.ended, timeout_s=5)
        second = playbacks.open(1, 7, spec, batches)
        assert second.token != first.token
        assert len(playbacks) == 1, "the ended one no longer counts against the cap"
        assert second.state()["tick"] == 0
    finally:
        playbacks.close_all()


def test_a_playback_draws_the_guide_arrows_only_where_the_trials_view_did(recorded):
    """A playback shows what the participant saw: a study trial of this version drew no
    guide arrows (server/live/loop.py), so its playback draws none; a trial recorded
    before drew Point and Go's, and its playback does (this trial enters rotation mode)."""
    spec, batches = recorded
    drawn = {}
    for guides in (False, True):
        run = Resimulation(replace(spec, guides=guides), batches)
        while run.advance():
            pass
        data = mujoco.MjData(run.model)
        drawn[guides] = {overlay.name for tick in range(run.ticks) for overlay in run.show(tick, data)}
    assert drawn == {False: set(), True: {"pointing", "rotation_goal"}}
