"""ticks.csv made column by column (decode_columns, numpy cells) is byte for byte the
text pandas writes of the frames built record by record (decode_batch, the plain
definition of the columns), on logs that use every corner of the format."""

import io
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from sqlmodel import Session

from study.export.cells import bool_cells, csv_text, float_cells, int_cells, text_cells
from study.export.csv_files import frame_of, write_csv
from study.export.formulas import neutralised
from study.export.ticks import FILE, LoggedTrial, batch_pages, frame_of_records, tick_frames, write_ticks
from study.participants.enrolment import create_study
from study.participants.progress import current_step, finish_trial, start_trial
from study.ticklog import decode_batch
from tests.lab import LAB_CONTACT
from tests.study.export_data import SHORT, SYSTEMS, MadeStudy, do_step, moving_records, store_log


@pytest.fixture
def session(engine):
    with Session(engine) as session:
        yield session


def varied_logs():
    """Logs that reach every branch: each task's progress, progress kept as JSON (keys
    that change, a key no task reports, a value that is not an object), a stored kind
    other than the codebook's (floats for an integer key, an integer for a number),
    every button, gaps, signed zeros, tiny and large numbers."""
    n = 90
    base = moving_records(n, seed=3)
    for i, record in enumerate(base):
        record["qd"] = [-0.0, 0.0, 1e-7 * (i + 1), -3.5e-5, 1e6 + i, 123456.78, math.pi]
        record["buttons"] = [["mode", "open", "close"], ["open"], []][i % 3]
        record["pinch_quat"] = [1.0, -0.0, 0.0, 2.0**-20]
    cereal = moving_records(
        n,
        progress=[
            {
                "particles_in_bowl": i,
                "particles_in_box": 200 - i,
                "particles_spilled": 0,
                "fraction_in_bowl": i / 200,
            }
            for i in range(n)
        ],
    )
    rotation = moving_records(
        n,
        progress=[
            {
                "dot_on_board": True,
                "dot_to_target_m": 0.1 / (i + 1),
                "dwell_s": 0.01 * i,
                "mystery": [i, 'x,"y"'],
            }
            if i % 7
            else {"dot_on_board": False, "dwell_s": 0}
            for i in range(n)
        ],
    )
    odd_kinds = moving_records(
        n,
        progress=[{"particles_in_bowl": float(i), "dwell_s": i, "door_angle_deg": -12.5} for i in range(n)],
    )
    not_an_object = moving_records(n, progress=[0.5 * i for i in range(n)])
    return [base, cereal, rotation, odd_kinds, not_an_object]


@pytest.fixture
def logged(session):
    logs = varied_logs()
    per_participant = 4  # the trial steps of SHORT's plan (two blocks of a practice and a trial)
    count = -(-len(logs) // per_participant)
    study, participants = create_study(
        session, SHORT, count, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=9
    )
    made = MadeStudy(study, participants)
    trials = []
    for number, records in enumerate(logs):
        participant = participants[number // per_participant]
        while current_step(session, participant).kind != "trial":
            do_step(session, made, participant, 1)
        trial = start_trial(session, participant, current_step(session, participant).key)
        store_log(session, trial, records, batch_ticks=[25, 7, 30, 1, 90][number])
        finish_trial(session, trial.id, "timeout", ticks=len(records))
        trials.append(LoggedTrial(trial.id, 'P,"01"' if number == 2 else participant.code))
    return trials


def by_records(session, trials, page_batches):
    """ticks.csv as pandas writes the frames built record by record."""
    out = io.StringIO()
    write_csv(frame_of(FILE, []), FILE, out)
    for trial in trials:
        for page in batch_pages(session, trial, page_batches=page_batches):
            records = [record for _, data in page for record in decode_batch(data)]
            write_csv(frame_of_records(trial.trial_id, trial.participant, records), FILE, out, header=False)
    return out.getvalue()


@pytest.mark.parametrize("page_batches", [1, 3, 40])
def test_ticks_csv_is_byte_for_byte_what_pandas_writes_of_the_records(session, logged, page_batches):
    out = io.StringIO()
    rows = write_ticks(session, logged, out, page_batches=page_batches)
    expected = by_records(session, logged, page_batches)
    assert rows == sum(1 for _ in expected.splitlines()) - 1
    assert out.getvalue() == expected
    assert '"P,""01"""' in out.getvalue(), "a participant code that needs quotes is quoted"


def test_the_pages_frames_equal_the_frames_of_the_records(session, logged):
    pages = list(tick_frames(session, logged, page_batches=4))
    expected = [
        frame_of_records(trial.trial_id, trial.participant, [r for _, d in page for r in decode_batch(d)])
        for trial in logged
        for page in batch_pages(session, trial, page_batches=4)
    ]
    assert len(pages) == len(expected)
    for page, frame in zip(pages, expected, strict=True):
        pd.testing.assert_frame_equal(page.reset_index(drop=True), frame.reset_index(drop=True))


# The cells, against pandas itself


def pandas_cells(series):
    """The cells pandas writes of ``series``, with a second column (a lone empty cell
    in a row of one column is written quoted)."""
    out = io.StringIO()
    pd.DataFrame({"x": series, "y": 1}).to_csv(out, index=False, header=False, lineterminator="\n")
    return out.getvalue()


def written(cells):
    return csv_text([cells, int_cells(np.ones(len(cells), np.int64))])


float32s = st.floats(width=32, allow_nan=True, allow_infinity=True)
float64s = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=150, deadline=None)
@given(st.lists(float32s, max_size=60))
@example([0.0, -0.0, 1e-4, 9.999999e-5, 999999.94, 1e6, 1.5e-45, 3.4028235e38, 0.1, 2.0**-20, 0.30078125])
def test_float32_cells_are_pandas_cells(values):
    array = np.array(values, dtype=np.float32)
    assert written(float_cells(array)) == pandas_cells(pd.Series(array))


@settings(max_examples=150, deadline=None)
@given(st.lists(float64s, max_size=60))
@example([0.0, -0.0, 1e-4, 1e16, 9999999999999998.0, 5e-324, 0.15, 0.1 + 0.2, 1 / 3, 2.0**60, 123.456e-300])
def test_float64_cells_are_pandas_cells(values):
    array = np.array(values, dtype=np.float64)
    assert written(float_cells(array)) == pandas_cells(pd.Series(array))


def test_many_float_values_of_every_bit_pattern_are_pandas_cells():
    rng = np.random.default_rng(16)
    singles = rng.integers(0, 2**32, size=20_000, dtype=np.uint64).astype(np.uint32).view(np.float32)
    doubles = rng.integers(0, 2**63, size=20_000, dtype=np.uint64).view(np.float64) * rng.choice(
        [-1, 1], 20_000
    )
    smooth = np.cumsum(rng.normal(0, 0.001, size=20_000))
    for array in (singles, doubles, smooth, smooth.astype(np.float32), np.round(smooth, 3)):
        assert written(float_cells(array)) == pandas_cells(pd.Series(array))


@given(st.lists(st.none() | st.integers(-(2**63), 2**63 - 1), max_size=40))
def test_integer_cells_are_pandas_cells(values):
    missing = np.array([v is None for v in values], dtype=bool)
    array = np.array([0 if v is None else v for v in values], dtype=np.int64)
    assert written(int_cells(array, missing)) == pandas_cells(pd.array(values, dtype="Int64"))


@given(st.lists(st.none() | st.booleans(), max_size=40))
def test_boolean_cells_are_pandas_cells(values):
    missing = np.array([v is None for v in values], dtype=bool)
    array = np.array([bool(v) for v in values], dtype=bool)
    assert written(bool_cells(array, missing)) == pandas_cells(
        pd.array(values, dtype="boolean").astype("Int8")
    )


text = st.text(st.characters(exclude_characters="\0", exclude_categories=["Cs"]), max_size=8)


@given(st.lists(st.none() | text, max_size=30))
@example([",", '"', "a\nb", "\r", "ü", "", " x ", None, "=1+1", "-1", "'x"])
def test_text_cells_are_pandas_cells_of_the_neutralised_text(values):
    """What write_csv writes of a text column: pandas' cells of each text with a quote
    before it where a spreadsheet would run it (study.export.formulas)."""
    neutral = [None if v is None else neutralised(v) for v in values]
    assert written(text_cells(np.array(values, dtype=object))) == pandas_cells(
        pd.Series(neutral, dtype="str")
    )


def test_a_text_cell_with_a_zero_byte_is_refused():
    with pytest.raises(ValueError, match="zero byte"):
        text_cells(np.array(["a\0b"], dtype=object))
