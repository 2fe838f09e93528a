"""A study trial's log records which views the participant's page showed (issue 18): a
``view`` event at each layout the page reports, the first with both cameras, stored by
the Recorder and carried by the export's trials.csv."""

import itertools
import time
import types

import pytest
from sqlmodel import Session, select

from controllers import JoystickSample
from server.live.cameras import ABOVE
from server.live.client_report import LAYOUTS, MAX_LAYOUT_EVENTS, ClientReport
from server.live.loop import TrialRecording
from server.live.session import LiveSession, TrialSpec
from server.trials.recorder import Recorder
from study.export.frames import _trial_rows
from study.storage.tables import Participant, TrialEvent
from tests.server.test_recording import _Listener, _stored, _trial
from tests.waiting import until

START = types.SimpleNamespace(t=0.0)
"""A trial's start tick, as far as its recording reads one (its time)."""
TRIAL_S = 2.5
STEP_S = 0.1
REPORT_EVERY = 6
"""A report every 0.6 s, as a page's come (about once a second), each followed by a flood."""
FLOOD = 60


@pytest.fixture
def recorder(engine):
    made = Recorder(engine)
    yield made
    made.close()


def test_the_views_the_page_showed_are_in_the_trial_log_and_the_export(engine, recorder, settings):
    trial_id = _trial(engine)
    listener = _Listener(recorder)
    spec = TrialSpec(trial_id, seed=3, noise=True, time_limit_s=TRIAL_S)
    session = LiveSession("views", "banana", "png", settings, trial=spec, listener=listener)
    reports = iter(["inset", "inset", "swapped", "enlarged"])
    try:
        for step in itertools.count():
            if listener.ended is not None:
                break
            if step % REPORT_EVERY == 0:
                session.report_client(ClientReport(60.0, False, next(reports, "enlarged")), time.monotonic())
                for layout in itertools.islice(itertools.cycle(LAYOUTS), FLOOD):  # all too soon: ignored
                    session.report_client(ClientReport(60.0, False, layout), time.monotonic())
            session.put_input(JoystickSample(y=0.5), time.monotonic())
            time.sleep(STEP_S)
        until(lambda: session.state()["trial_over"])
        session.report_client(ClientReport(60.0, False, "swapped"), time.monotonic())  # after the end
    finally:
        session.close("the test is over")
    assert recorder.flush()
    _, events = _stored(engine, trial_id)
    views = [event for event in events if event.kind == "view"]
    assert [event.detail["layout"] for event in views] == ["inset", "swapped", "enlarged"], (
        "each change, once; the reports that came too soon after one taken (the floods) ignored"
    )
    assert views[0].detail["cameras"]["above"] == ABOVE.as_record()
    assert views[0].detail["cameras"]["seat"]["position_m"] == [-0.32, 0.42, 0.75], "kitchen.xml's user_view"
    assert all("cameras" not in event.detail for event in views[1:])
    ticks = [event.tick for event in views]
    assert ticks[0] < ticks[1] < ticks[2], "at the ticks the reports arrived"
    assert all(0.0 <= event.t <= TRIAL_S for event in views)
    with Session(engine) as db:
        participants = {p.id: p for p in db.exec(select(Participant)).all()}
        (row,) = _trial_rows(db, participants)
    shown = [part.split("@") for part in row["views"].split(";")]
    assert [layout for layout, _ in shown] == ["inset", "swapped", "enlarged"]
    assert [float(t) for _, t in shown] == [round(event.t, 2) for event in views]


def test_a_trials_log_keeps_a_bounded_number_of_layouts():
    recording = TrialRecording(TrialSpec(1, seed=3), START)
    recording.begin(0.0, "view")
    for layout in itertools.islice(itertools.cycle(LAYOUTS), 10 * MAX_LAYOUT_EVENTS):
        recording.note_layout(layout, {})
    notes = recording.take_notes()
    assert len(notes) == MAX_LAYOUT_EVENTS
    assert len({note["detail"]["layout"] for note in notes}) == len(LAYOUTS), "each change, up to the cap"


def test_the_time_a_trials_session_gave_up_is_logged_and_exported(engine):
    """A session fallen too far behind real time gives the time up (server/live/loop.py):
    the trial's simulated time ran that much slower, which its log and trials.csv say."""
    recording = TrialRecording(TrialSpec(1, seed=3), START)
    recording.note_given_up(0.4)  # before its clock starts: no trial time ran slow
    recording.begin(0.0, "view")
    recording.note_given_up(0.3)
    recording.note_given_up(1.25)
    notes = recording.take_notes()
    assert [(note["kind"], note["detail"]["given_up_s"]) for note in notes] == [
        ("slowed", 0.3),
        ("slowed", 1.25),
    ]

    trial_id = _trial(engine)
    with Session(engine) as db:
        for note in notes:
            db.add(
                TrialEvent(
                    trial_id=trial_id, preset_version="7", tick=0, t=0.0, kind="slowed", detail=note["detail"]
                )
            )
        db.commit()
        participants = {p.id: p for p in db.exec(select(Participant)).all()}
        (row,) = _trial_rows(db, participants)
    assert row["slowed_s"] == pytest.approx(1.55), "all the time given up"
