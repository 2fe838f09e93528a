"""A batch of tick records survives its blob: what the control system took exactly, the
arm's state to float32, and anything that is not a batch is refused by name."""

import math
import struct
import zlib

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from study import StudyError
from study.ticklog import MAGIC, TICK_FIELDS, TickLogError, decode_batch, encode_batch, events_of, records_of
from tests.ticks import tick_records

EXACT = ("tick", "t", "axes", "buttons", "present", "mode", "success")
FLOAT32 = ("q", "qd", "gripper", "gripper_command", "pinch_pos", "pinch_quat")

axis = st.floats(-1.0, 1.0, allow_nan=False)
finite = st.floats(-10.0, 10.0, allow_nan=False, width=64)


def vector(n):
    return st.lists(finite, min_size=n, max_size=n)


@st.composite
def progress_dicts(draw, n):
    """Progress as the tasks report it: the same keys every tick, numbers and flags;
    or, now and then, anything JSON holds."""
    if draw(st.booleans()):
        keys = draw(st.lists(st.sampled_from(["distance_m", "in_bowl", "particles", "dwell_s"]), unique=True))
        kinds = {key: draw(st.sampled_from(["bool", "int", "float"])) for key in keys}
        value = {"bool": st.booleans(), "int": st.integers(-(2**40), 2**40), "float": finite}
        return [{key: draw(value[kind]) for key, kind in kinds.items()} for _ in range(n)]
    json_value = st.none() | st.booleans() | st.text(max_size=5) | st.integers(-100, 100)
    return [draw(st.dictionaries(st.text(max_size=4), json_value, max_size=3)) for _ in range(n)]


@st.composite
def batches(draw):
    n = draw(st.integers(0, 30))
    first = draw(st.integers(0, 10**6))
    progress = draw(progress_dicts(n))
    return [
        {
            "tick": first + i,
            "t": draw(st.floats(0.0, 1e4, allow_nan=False)),
            "axes": draw(st.lists(axis, min_size=3, max_size=3)),
            "buttons": sorted(draw(st.sets(st.sampled_from(["mode", "open", "close"])))),
            "present": draw(st.booleans()),
            "mode": draw(st.sampled_from(["translation", "rotation", "gripper"])),
            "q": draw(vector(7)),
            "qd": draw(vector(7)),
            "gripper": draw(st.floats(0.0, 1.0)),
            "gripper_command": draw(st.sampled_from([0.0, 1.0])),
            "pinch_pos": draw(vector(3)),
            "pinch_quat": draw(vector(4)),
            "success": draw(st.booleans()),
            "progress": progress[i],
            "x2": [1.0, 0.0, 0.0],  # drive records carry more than is stored
        }
        for i in range(n)
    ]


def _float32_close(stored, given):
    if isinstance(given, list):
        return all(_float32_close(s, g) for s, g in zip(stored, given, strict=True))
    return math.isclose(stored, given, rel_tol=2**-23, abs_tol=1e-30)


@given(batches())
@example([])
def test_a_batch_round_trips(records):
    stored = decode_batch(encode_batch(records))
    assert len(stored) == len(records)
    for back, record in zip(stored, records, strict=True):
        assert set(back) == set(TICK_FIELDS)
        for field in EXACT:
            assert back[field] == record[field], field
        for field in FLOAT32:
            assert _float32_close(back[field], record[field]), field
        for key, value in record["progress"].items():
            assert type(back["progress"][key]) is type(value)
            assert (
                _float32_close(back["progress"][key], value)
                if isinstance(value, float)
                else back["progress"][key] == value
            )
        assert set(back["progress"]) == set(record["progress"])


@given(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=90))
def test_axes_are_bit_exact(values):
    """The joystick sample is what replays a trial: not a bit of it may change."""
    n = len(values) // 3
    axes = [values[3 * i : 3 * i + 3] for i in range(n)]
    stored = decode_batch(encode_batch(tick_records(n, axes=axes)))
    assert [r["axes"] for r in stored] == axes
    assert all(
        struct.pack("<3d", *r["axes"]) == struct.pack("<3d", *g) for r, g in zip(stored, axes, strict=True)
    )


def test_a_second_of_ticks_is_compact():
    """A trial of 100 Hz ticks with the stick moving is well under 10 kB per second (drive
    records of a real scene are measured in docs/trial-log.md)."""
    n = 100
    axes = [[math.sin(i / 7), math.cos(i / 11), 0.0] for i in range(n)]
    q = [[0.1 * math.sin(i / 50 + j) for j in range(7)] for i in range(n)]
    blob = encode_batch(tick_records(n, axes=axes, q=q, qd=q))
    assert len(blob) < 10_000


def test_a_record_without_a_field_is_refused_by_name():
    record = tick_records(1)[0]
    del record["qd"]
    with pytest.raises(TickLogError, match=r"record 1 has no qd \(a record has tick, t, axes"):
        encode_batch([record])


@pytest.mark.parametrize(
    ("field", "value", "problem"),
    [("q", [0.0] * 6, "field 'q' cannot be stored: shape"), ("t", float("nan"), "not finite")],
)
def test_values_that_cannot_be_stored_are_refused(field, value, problem):
    with pytest.raises(TickLogError, match=problem):
        encode_batch(tick_records(1, **{field: [value]}))


@pytest.mark.parametrize(
    ("blob", "problem"),
    [
        (b"", "not a tick-log batch: a batch starts with b'PGTL'"),
        (b'{"t": 0.0}', "not a tick-log batch"),
        (zlib.compress(b"[]"), "not a tick-log batch"),
        (MAGIC + bytes([9]) + b"x", "version 9 is not known; this code reads version 1"),
        (MAGIC, "version None is not known"),
        (MAGIC + bytes([1]) + b"not zlib", "a corrupt tick-log batch"),
        (MAGIC + bytes([1]) + zlib.compress(b"\x00\x00\x00\x02{}"), "a corrupt tick-log batch"),
    ],
)
def test_foreign_and_corrupt_blobs_are_refused(blob, problem):
    with pytest.raises(TickLogError, match=problem) as refused:
        decode_batch(blob)
    assert isinstance(refused.value, StudyError)


@pytest.mark.parametrize("cut", [1, 10, 100])
def test_a_truncated_batch_is_refused(cut):
    blob = encode_batch(tick_records(20))
    with pytest.raises(TickLogError, match="corrupt"):
        decode_batch(blob[:-cut])


def test_a_batch_with_a_column_cut_short_is_refused():
    payload = zlib.decompress(encode_batch(tick_records(20))[5:])
    with pytest.raises(TickLogError, match="cut short"):
        decode_batch(MAGIC + bytes([1]) + zlib.compress(payload[:-8]))
    with pytest.raises(TickLogError, match="after its last column"):
        decode_batch(MAGIC + bytes([1]) + zlib.compress(payload + b"extra"))


def test_events_are_the_changes_of_mode_and_gripper_and_the_first_success():
    modes = ["translation", "translation", "rotation", "rotation", "translation", "translation"]
    gripper = [0.0, 0.0, 0.0, 1.0, 1.0, 0.0]
    success = [False, False, False, False, True, True]
    records = tick_records(6, mode=modes, gripper_command=gripper, success=success)
    events = events_of(records)
    assert [(e["tick"], e["kind"]) for e in events] == [
        (2, "mode_switch"),
        (3, "gripper"),
        (4, "mode_switch"),
        (4, "success"),
        (5, "gripper"),
    ]
    assert events[0]["detail"] == {"from": "translation", "to": "rotation"}
    assert events[1]["detail"]["command"] == "close"
    assert events[4]["detail"]["command"] == "open"
    assert events[0]["t"] == records[2]["t"]


def test_events_continue_across_batches():
    """A batch's first record is compared with the last one of the batch before."""
    records = tick_records(4, mode=["translation", "translation", "rotation", "rotation"])
    split = [*events_of(records[:2]), *events_of(records[2:], records[1])]
    assert split == events_of(records)
    assert events_of(records[2:]) == [], "without the record before, a batch's first is no change"


class _Row:
    def __init__(self, seq, first_tick, n_ticks, data):
        self.seq, self.first_tick, self.n_ticks, self.data = seq, first_tick, n_ticks, data


def _stored(*spans):
    """Stored batches holding ticks [first, first + n) each, numbered in order."""
    return [_Row(seq, first, n, encode_batch(tick_records(n, first))) for seq, (first, n) in enumerate(spans)]


def test_a_trials_log_is_its_batches_in_order():
    batches = _stored((0, 25), (25, 25), (50, 7))
    records = records_of(reversed(batches))
    assert [r["tick"] for r in records] == list(range(57))


@pytest.mark.parametrize(
    ("batches", "problem"),
    [
        (_stored((0, 25), (25, 25))[1:], "batch 1 begins at tick 25, where batch 0 at tick 0 was due"),
        (
            [_stored((0, 25), (25, 25), (50, 25))[i] for i in (0, 2)],
            "batch 2 begins at tick 50, where batch 1",
        ),
        ([_Row(0, 0, 30, encode_batch(tick_records(25)))], "does not hold the ticks 0 to 29 it names"),
    ],
)
def test_a_log_with_a_gap_is_refused_not_shortened(batches, problem):
    with pytest.raises(TickLogError, match=problem):
        records_of(batches)
