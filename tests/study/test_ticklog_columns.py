"""decode_columns gives a batch's records as one array per field: the same values as
decode_batch's records, and the same refusals."""

import numpy as np
import pytest
from hypothesis import given

from study.ticklog import TickLogError, decode_batch, decode_columns, encode_batch
from tests.study.test_ticklog import batches
from tests.ticks import tick_records

NUMERIC_FIELDS = (
    "tick",
    "t",
    "axes",
    "present",
    "q",
    "qd",
    "gripper",
    "gripper_command",
    "pinch_pos",
    "pinch_quat",
    "success",
)


def records_from(columns, n):
    """Records again from the columns, field by field, as decode_batch makes them."""
    buttons = sorted(key.removeprefix("buttons.") for key in columns if key.startswith("buttons."))
    progress_keys = [key for key in columns if key.startswith("progress.")]
    out = []
    for i in range(n):
        record = {field: columns[field][i].tolist() for field in NUMERIC_FIELDS}
        record["mode"] = str(columns["mode"][i])
        record["buttons"] = [b for b in buttons if columns[f"buttons.{b}"][i]]
        if "progress" in columns:
            record["progress"] = columns["progress"][i]
        else:
            record["progress"] = {
                key.removeprefix("progress."): columns[key][i].item() for key in progress_keys
            }
        out.append(record)
    return out


@given(batches())
def test_the_columns_hold_the_records_values(records):
    blob = encode_batch(records)
    columns = decode_columns(blob)
    decoded = decode_batch(blob)
    n = len(records)
    assert all(len(column) == n for column in columns.values())
    assert columns["tick"].dtype == np.int64
    assert columns["t"].dtype == np.float64
    assert columns["axes"].shape == (n, 3)
    assert columns["q"].shape == (n, 7)
    assert columns["present"].dtype == columns["success"].dtype == np.dtype(bool)
    again = records_from(columns, n)
    for mine, theirs in zip(again, decoded, strict=True):
        assert {k: v for k, v in mine.items() if k != "buttons"} == {
            k: v for k, v in theirs.items() if k != "buttons"
        }
        assert sorted(mine["buttons"]) == sorted(theirs["buttons"])


def test_the_axes_keep_every_bit_and_the_sign_of_zero():
    values = [[-0.0, 1e-300, 0.1 + 0.2]]
    columns = decode_columns(encode_batch(tick_records(1, axes=values)))
    assert columns["axes"].tobytes() == np.array(values, dtype=np.float64).tobytes()


def test_progress_that_changes_keys_is_kept_as_objects():
    progress = [{"dot_on_board": False}, {"dot_on_board": True, "dot_to_target_m": 0.02}]
    columns = decode_columns(encode_batch(tick_records(2, progress=progress)))
    assert "progress" in columns
    assert not any(key.startswith("progress.") for key in columns)
    assert list(columns["progress"]) == progress


def test_uniform_progress_is_a_column_per_key():
    progress = [{"banana_in_bowl": i == 2, "particles": i, "distance_m": 0.5 / (i + 1)} for i in range(3)]
    columns = decode_columns(encode_batch(tick_records(3, progress=progress)))
    assert columns["progress.banana_in_bowl"].tolist() == [False, False, True]
    assert columns["progress.particles"].dtype == np.int64
    assert columns["progress.distance_m"].dtype == np.float32


@pytest.mark.parametrize(
    ("blob", "problem"),
    [(b"XXXX\x01", "not a tick-log batch"), (b"PGTL\x07", "version 7"), (b"PGTL\x01garbage", "corrupt")],
)
def test_what_decode_batch_refuses_decode_columns_refuses_alike(blob, problem):
    for decode in (decode_batch, decode_columns):
        with pytest.raises(TickLogError, match=problem):
            decode(blob)


def test_an_empty_batch_has_empty_columns():
    columns = decode_columns(encode_batch([]))
    assert len(columns["tick"]) == 0
    assert columns["axes"].shape == (0, 3)
