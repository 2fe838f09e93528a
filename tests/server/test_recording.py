"""A study trial's log goes from the live session's process to the database: every tick,
in batches committed by one writer, at most a second after the tick; a batch the
Recorder is given is never lost."""

import logging
import multiprocessing
import os
import signal
import threading
import time

import pytest
import sqlalchemy as sa
from sqlmodel import Session, select

from controllers import JoystickSample
from server.live.messages import Shown
from server.live.session import LiveSession
from server.live.session_process import serve
from server.live.trial_log import LOG_BATCH_S, Ticks, TrialEnded, TrialSpec
from server.simprocess.messages import Close
from server.trials import recorder as recorder_module
from server.trials.recorder import Recorder
from study.storage.tables import Participant, Study, TickBatch, Trial, TrialEvent
from study.ticklog import decode_batch, encode_batch
from tests.ticks import tick_records
from tests.waiting import until

DB_BOUND_S = 1.0
"""The issue: samples are in the database at most one second after their tick."""


def _trial(engine, preset_version="7", token="t" * 32):
    """A running trial row (with its study and participant, whose link is ``token``), its id."""
    with Session(engine) as session:
        study = Study(
            name="s",
            preset="paper-user-study",
            preset_version=preset_version,
            protocol={},
            settings={},
            seed=1,
        )
        session.add(study)
        session.flush()
        participant = Participant(
            study_id=study.id,
            preset_version=preset_version,
            code="P01",
            token=token,
            slot=0,
            system_order=["png"],
            task_order=["banana"],
        )
        session.add(participant)
        session.flush()
        trial = Trial(
            participant_id=participant.id,
            preset_version=preset_version,
            step_key="b1-trial-1",
            block=1,
            system="png",
            task="banana",
            kind="recorded",
            index=1,
            seed=3,
            modes=["translation", "rotation"],
            settings={},
        )
        session.add(trial)
        session.commit()
        return trial.id


def _batch(trial_id, seq, n=25, events=()):
    records = tick_records(n, seq * n, progress=[{"banana_in_bowl": False}] * n)
    return Ticks(
        trial_id=trial_id,
        seq=seq,
        first_tick=seq * n,
        blob=encode_batch(records),
        n=n,
        t_first=records[0]["t"],
        t_last=records[-1]["t"],
        events=tuple(events),
        first_tick_s=time.monotonic(),
    )


def _stored(engine, trial_id):
    with Session(engine) as session:
        batches = session.exec(
            select(TickBatch).where(TickBatch.trial_id == trial_id).order_by(TickBatch.seq)
        ).all()
        events = session.exec(
            select(TrialEvent).where(TrialEvent.trial_id == trial_id).order_by(TrialEvent.id)
        ).all()
        return list(batches), list(events)


@pytest.fixture
def recorder(engine):
    made = Recorder(engine)
    yield made
    made.close()


def test_each_batch_is_stored_with_its_events(engine, recorder):
    trial_id = _trial(engine)
    start = {"tick": 0, "t": 0.0, "kind": "start", "detail": {"seed": 3}}
    switch = {
        "tick": 30,
        "t": 0.3,
        "kind": "mode_switch",
        "detail": {"from": "translation", "to": "rotation"},
    }
    for seq, events in enumerate([(start,), (switch,), ()]):
        recorder.put(_batch(trial_id, seq, events=events))
    assert recorder.flush()
    batches, events = _stored(engine, trial_id)
    assert [(b.seq, b.first_tick, b.n_ticks) for b in batches] == [(0, 0, 25), (1, 25, 25), (2, 50, 25)]
    assert {b.preset_version for b in batches} == {"7"}, "the rows carry the trial's preset version"
    ticks = [r["tick"] for b in batches for r in decode_batch(b.data)]
    assert ticks == list(range(75))
    assert [(e.kind, e.tick, e.t, e.detail) for e in events] == [
        ("start", 0, 0.0, {"seed": 3}),
        ("mode_switch", 30, 0.3, {"from": "translation", "to": "rotation"}),
    ]
    assert recorder.failed == []


@pytest.mark.parametrize(
    "error",
    [
        sa.exc.OperationalError("INSERT ...", {}, Exception("database is locked")),
        sa.exc.InterfaceError("INSERT ...", {}, Exception("the connection is closed")),
    ],
    ids=["locked", "connection closed"],
)
def test_a_transient_failure_is_retried_until_the_batch_is_in(engine, recorder, monkeypatch, error):
    """The database locked or gone for a moment (OperationalError), or the connection
    lost under us (InterfaceError, as psycopg says after a server restart): the batch
    waits and goes in, and the ones after it too, in order."""
    monkeypatch.setattr(recorder_module, "RETRY_FIRST_S", 0.01)
    trial_id = _trial(engine)
    write, failures = Recorder._write, []

    def flaky(self, batch):
        if len(failures) < 3:
            failures.append(batch.seq)
            raise error
        write(self, batch)

    monkeypatch.setattr(Recorder, "_write", flaky)
    for seq in range(3):
        recorder.put(_batch(trial_id, seq))
    assert recorder.flush()
    assert failures == [0, 0, 0]
    batches, _ = _stored(engine, trial_id)
    assert [b.seq for b in batches] == [0, 1, 2]
    assert recorder.failed == []


def test_a_batch_that_cannot_be_written_is_kept_and_logged(engine, recorder, caplog):
    """A batch of a trial that does not exist fails for good: it is kept, said, and the
    batches after it are written."""
    trial_id = _trial(engine)
    orphan = _batch(trial_id + 100, 0)
    with caplog.at_level(logging.ERROR, logger="server.trials.recorder"):
        recorder.put(orphan)
        recorder.put(_batch(trial_id, 0))
        assert recorder.flush()
    assert recorder.failed == [orphan]
    assert f"trial {trial_id + 100}: tick batch 0 cannot be written; kept" in caplog.text
    assert [b.seq for b in _stored(engine, trial_id)[0]] == [0]


def test_the_same_batch_twice_is_stored_once(engine, recorder):
    """A batch put again (a retried hand-over) is already there: nothing fails, nothing doubles."""
    trial_id = _trial(engine)
    batch = _batch(trial_id, 0)
    recorder.put(batch)
    recorder.put(batch)
    assert recorder.flush()
    assert len(_stored(engine, trial_id)[0]) == 1
    assert recorder.failed == []


def test_a_flush_for_one_trial_waits_for_its_batches_only(engine, recorder, monkeypatch):
    """A trial's end waits for its own batches, not for those other trials put after
    them (which, on a busy server, keep coming)."""
    ended, running = _trial(engine), _trial(engine, token="u" * 32)
    write, release = Recorder._write, threading.Event()

    def slow_for_the_running_trial(self, batch):
        if batch.trial_id == running:
            release.wait(timeout=10.0)
        write(self, batch)

    monkeypatch.setattr(Recorder, "_write", slow_for_the_running_trial)
    recorder.put(_batch(ended, 0))
    recorder.put(_batch(running, 0))
    try:
        assert recorder.flush(timeout_s=2.0, trial_id=ended)
        assert not recorder.flush(timeout_s=0.2), "the other trial's batch is still being written"
    finally:
        release.set()
    assert recorder.flush()
    assert [b.seq for b in _stored(engine, ended)[0]] == [0]


def test_closing_while_the_database_fails_keeps_the_batches(engine, monkeypatch):
    recorder = Recorder(engine)
    trial_id = _trial(engine)

    def down(self, batch):
        raise sa.exc.OperationalError("INSERT ...", {}, Exception("server closed the connection"))

    monkeypatch.setattr(Recorder, "_write", down)
    batches = [_batch(trial_id, seq) for seq in range(3)]
    for batch in batches:
        recorder.put(batch)
    recorder.close(timeout_s=0.3)
    assert recorder.failed == batches, "every batch is still there, for the operator"
    with pytest.raises(RuntimeError, match="closed"):
        recorder.put(_batch(trial_id, 3))


class _Listener:
    """What the trial runner does with a trial's messages: batches to the Recorder (if any)."""

    def __init__(self, recorder=None):
        self.recorder, self.batches, self.arrivals, self.ended = recorder, [], [], None

    def on_ticks(self, batch):
        self.arrivals.append(time.monotonic() - batch.first_tick_s)
        self.batches.append(batch)
        if self.recorder is not None:
            self.recorder.put(batch)

    def on_trial_end(self, ended):
        self.ended = ended


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_live_trial_is_in_the_database_within_a_second_of_each_tick(engine, recorder, settings):
    trial_id = _trial(engine)
    listener = _Listener(recorder)
    spec = TrialSpec(trial_id, seed=3, noise=True, time_limit_s=2.0)
    session = LiveSession("recorded", "banana", "png", settings, trial=spec, listener=listener)
    try:
        stored_during = []
        while listener.ended is None:
            session.put_input(JoystickSample(y=0.6, x=0.2), time.monotonic())
            stored_during.append(len(_stored(engine, trial_id)[0]))
            time.sleep(0.05)
            assert session.running
        state = until(lambda: session.state() if session.state()["trial_over"] else None)
    finally:
        session.close("the test is over")
    assert recorder.flush()
    assert state["outcome"] == listener.ended.outcome == "timeout"
    batches, events = _stored(engine, trial_id)
    records = [r for b in batches for r in decode_batch(b.data)]
    assert [r["tick"] for r in records] == list(range(listener.ended.ticks)), "every tick, once, in order"
    assert records[-1]["t"] == pytest.approx(2.0)
    assert max(stored_during) >= 2, "batches were in the database while the trial ran"
    assert len(batches) >= 2.0 / LOG_BATCH_S - 1
    assert max(listener.arrivals) <= DB_BOUND_S, "samples reach the web server well within a second"
    assert max(recorder.delay_s) <= DB_BOUND_S, "and are committed within a second of their tick"
    kinds = [e.kind for e in events]
    assert kinds[0] == "start"
    assert kinds[-1] == "timeout"


def test_after_the_trial_ends_the_arm_holds_and_input_is_ignored(settings):
    """A trial that ended stays over: the state says so, and the stick moves nothing."""
    trial = TrialSpec(1, seed=2, noise=False, time_limit_s=0.3)
    session = LiveSession("over", "banana", "png", settings, trial=trial)
    try:
        session.view_shown(time.monotonic())  # the trial's clock starts
        until(lambda: session.state()["trial_over"])
        time.sleep(0.1)
        held = session.state()["pinch_pos"]
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            session.put_input(JoystickSample(y=1.0), time.monotonic())
            time.sleep(1 / 60)
        after = session.state()
    finally:
        session.close("the test is over")
    assert after["outcome"] == "timeout"
    assert after["t"] > 0.7, "the scene still runs"
    moved = sum((a - b) ** 2 for a, b in zip(after["pinch_pos"], held, strict=True)) ** 0.5
    assert moved < 0.002, "full stick for half a second moved the pinch less than 2 mm"
    assert not after["present"], "nobody is at the stick of a trial that is over"


def test_a_trial_ends_at_its_first_success(settings, monkeypatch):
    """The session ends the trial itself at the first tick of success: that tick is its
    last, the last batch goes before the end, and no tick is recorded after it (the
    session's end of the pipe, run in a thread here, with a task that succeeds at 0.3 s)."""
    from scenes import TaskStatus
    from scenes.tasks.cabinet import CabinetTask

    def done_at_0_3_s(self, model, data):
        return TaskStatus(success=data.time >= 0.3 - 1e-9, progress={"door_angle_deg": 0.0})

    monkeypatch.setattr(CabinetTask, "observe", done_at_0_3_s)
    ours, theirs = multiprocessing.Pipe()
    spec = TrialSpec(5, seed=1, noise=True, time_limit_s=10.0)
    session = threading.Thread(
        target=serve, args=(theirs, "cabinet", "png", settings), kwargs={"trial": spec}
    )
    session.start()
    ours.send(Shown(time.monotonic()))  # its page's view has drawn: the trial's clock starts
    messages = []
    try:
        while not messages or not isinstance(messages[-1], TrialEnded):
            assert ours.poll(5.0), "the session keeps talking"
            message = ours.recv()
            if isinstance(message, Ticks | TrialEnded):
                messages.append(message)
        listen_until = time.monotonic() + 3 * LOG_BATCH_S  # state updates go on: listen for a while
        while time.monotonic() < listen_until:
            if ours.poll(0.1):
                late = ours.recv()
                assert not isinstance(late, Ticks | TrialEnded), "nothing is recorded after the end"
    finally:
        ours.send(Close())
        session.join(5.0)
    *batches, ended = messages
    records = [r for b in batches for r in decode_batch(b.blob)]
    assert ended == TrialEnded(5, "success", len(records))
    assert records[-1]["success"]
    assert records[-1]["t"] == pytest.approx(0.3)
    assert not any(r["success"] for r in records[:-1])
    assert [e["kind"] for e in batches[-1].events][-1] == "success"


@pytest.mark.parametrize(
    ("options", "problem"),
    [
        ({"control": {"speed": 1.0}}, r"unknown control settings \['speed'\]; valid: linear_speed_m_s"),
        ({"control": {"alpha_rad": -1.0}}, "alpha_rad must be a positive number"),
        (
            {"scene_options": {"colour": "red"}},
            r"unknown options \['colour'\] for scene 'cabinet'; valid: open_angle_deg",
        ),
        (
            {"scene_options": {"goal": 3}, "scene": "banana"},
            r"unknown options \['goal'\] for scene 'banana'; valid: none",
        ),
        ({"scene_options": {"open_angle_deg": "wide"}}, r"options .* for scene 'cabinet' are not valid"),
        ({"scene_options": {"open_angle_deg": 150.0}}, r"open_angle_deg must be in \(.*, 120\], got 150"),
    ],
)
def test_settings_a_session_cannot_run_are_refused(settings, options, problem):
    from server.live.errors import SessionRefusedError

    options = {"scene": "cabinet"} | options
    with pytest.raises(SessionRefusedError, match=problem):
        LiveSession("refused", options.pop("scene"), "png", settings, **options).close("not refused?")


def test_a_killed_session_loses_at_most_the_batch_it_was_making(settings):
    """Every batch sent before a SIGKILL is whole and in order; what is lost is less
    than the batch period (and the time its sending takes)."""
    listener = _Listener()
    trial = TrialSpec(1, seed=1, time_limit_s=None)
    session = LiveSession("killed", "banana", "png", settings, trial=trial, listener=listener)
    try:
        session.view_shown(time.monotonic())
        until(lambda: session.state()["t"] > 1.0)
        t_killed = session.state()["t"]
        os.kill(session.pid, signal.SIGKILL)
        until(lambda: not session.running)
    finally:
        session.close("the test is over")
    records = [r for b in listener.batches for r in decode_batch(b.blob)]
    assert [r["tick"] for r in records] == list(range(len(records)))
    assert records[-1]["t"] >= t_killed - LOG_BATCH_S - 0.1, "the state lags its tick by at most 0.05 s"
    assert listener.ended is None
