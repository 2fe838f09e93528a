"""ticks.csv is streamed: writing a trial's log holds one page of batches at a time,
so the memory it takes does not grow with the log (measured with tracemalloc)."""

import io
import tracemalloc

import pytest
from sqlmodel import Session, col, select

from study.export.ticks import PAGE_BATCHES, LoggedTrial, write_ticks
from study.participants.enrolment import create_study
from study.participants.progress import current_step, finish_trial, start_trial
from study.storage.tables import TickBatch
from study.ticklog import records_of
from tests.lab import LAB_CONTACT
from tests.study.export_data import BATCH_TICKS, SHORT, SYSTEMS, MadeStudy, do_step, moving_records, store_log


class CountingSink(io.TextIOBase):
    """A text stream that keeps nothing but how many characters it was given."""

    def __init__(self):
        self.chars = 0

    def writable(self):
        return True

    def write(self, text):
        self.chars += len(text)
        return len(text)


@pytest.fixture
def session(engine):
    with Session(engine) as session:
        yield session


def long_trials(session, batches_each):
    """One participant's trials with logs of ``batches_each`` stored batches each."""
    study, (participant,) = create_study(
        session, SHORT, 1, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=5
    )
    made = MadeStudy(study, [participant])
    trials = []
    for batches in batches_each:
        while current_step(session, participant).kind != "trial":
            do_step(session, made, participant, 1)
        trial = start_trial(session, participant, current_step(session, participant).key)
        page = moving_records(BATCH_TICKS * batches, success=False)
        store_log(session, trial, page)
        finish_trial(session, trial.id, "timeout", ticks=len(page))
        del page
        trials.append(LoggedTrial(trial.id, participant.code))
    return trials


def peak_bytes(session, trial):
    sink = CountingSink()
    tracemalloc.start()
    try:
        rows = write_ticks(session, [trial], sink)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert sink.chars > 0
    return peak, rows, sink.chars


def decoded_log_bytes(session, trial):
    """The memory the trial's whole log takes decoded (what streaming avoids)."""
    batches = session.exec(select(TickBatch).where(col(TickBatch.trial_id) == trial.trial_id)).all()
    tracemalloc.start()
    try:
        log = records_of(batches)
        size, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(log) > 0
    return size


def test_writing_ticks_takes_the_same_memory_for_a_log_four_times_as_long(session):
    short_batches, long_batches = 2 * PAGE_BATCHES, 8 * PAGE_BATCHES
    short, long = long_trials(session, [short_batches, long_batches])
    peak_bytes(session, short)  # warm up: the queries' compiled forms are cached once
    short_peak, short_rows, _ = peak_bytes(session, short)
    long_peak, long_rows, _ = peak_bytes(session, long)
    assert (short_rows, long_rows) == (BATCH_TICKS * short_batches, BATCH_TICKS * long_batches)
    assert long_peak < 1.2 * short_peak, (short_peak, long_peak)
    assert long_peak < decoded_log_bytes(session, long) / 3, "far below the whole log decoded"
