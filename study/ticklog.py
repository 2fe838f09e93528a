"""A trial's log of control ticks, stored in batches: the blob format and the events in it.

A record is a `pointandgo drive` line of the tick (server/teleop.py ``Tick.as_record``)
with ``present`` (whether anyone was at the stick) and ``tick`` (0-based index in
the trial; tick 0 is the trial's start, before any input). A batch of records is
stored as one blob (``TickBatch.data``):

    b"PGTL" | version (1 byte) | zlib( header length (4 bytes, big-endian) | JSON header | columns )

The header names each column, its numpy dtype and shape; the columns follow in
its order, each stored component by component with its bytes shuffled (all first
bytes of a component, then all second bytes ...), which lets zlib find the
repetition in slowly changing numbers. What the control system took is kept
exactly (``axes`` as float64, ``buttons``, ``present``), and so are ``tick``,
``t``, ``mode`` and ``success``; the arm's state (``q``, ``qd``, the pinch pose,
the gripper) and numeric progress are float32 (7 significant digits: 0.1 µm at
the arm's reach). See docs/trial-log.md for every field, unit and frame.
"""

from __future__ import annotations

import contextlib
import json
import math
import struct
import zlib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from study.errors import StudyError

MAGIC = b"PGTL"
VERSION = 1
ZLIB_LEVEL = 6
"""zlib's default: level 9 made batches 1 % smaller for twice the time (docs/trial-log.md)."""

TICK_FIELDS = (
    "tick",
    "t",
    "axes",
    "buttons",
    "present",
    "mode",
    "q",
    "qd",
    "gripper",
    "gripper_command",
    "pinch_pos",
    "pinch_quat",
    "success",
    "progress",
)
"""The fields of a stored record, in the order of the columns."""

_NUMERIC_COLUMNS: dict[str, tuple[str, tuple[int, ...]]] = {
    "tick": ("<i8", ()),
    "t": ("<f8", ()),  # [s] simulated, from the trial's start
    "axes": ("<f8", (3,)),  # [x, y, twist] in [-1, 1], as the control system took them
    "present": ("u1", ()),
    "q": ("<f4", (7,)),  # [rad] joints 1-7
    "qd": ("<f4", (7,)),  # [rad/s]
    "gripper": ("<f4", ()),  # measured closure, 0 open ... 1 closed
    "gripper_command": ("<f4", ()),  # 0 open, 1 closed
    "pinch_pos": ("<f4", (3,)),  # [m] base frame
    "pinch_quat": ("<f4", (4,)),  # wxyz, base frame
    "success": ("u1", ()),
}

Record = Mapping[str, Any]


class TickLogError(StudyError, ValueError):
    """Records that cannot be stored, or a blob that is not a tick-log batch."""


def encode_batch(records: Sequence[Record]) -> bytes:
    """One blob for consecutive tick records (each with every field of TICK_FIELDS)."""
    for number, record in enumerate(records, start=1):
        missing = [field for field in TICK_FIELDS if field not in record]
        if missing:
            raise TickLogError(
                f"record {number} has no {', '.join(missing)} (a record has {', '.join(TICK_FIELDS)})"
            )
    n = len(records)
    modes = sorted({str(record["mode"]) for record in records})
    buttons = sorted({str(b) for record in records for b in record["buttons"]})
    columns: list[tuple[str, np.ndarray]] = []
    for name, (dtype, shape) in _NUMERIC_COLUMNS.items():
        columns.append((name, _column(name, [record[name] for record in records], dtype, (n, *shape))))
    mode_index = {mode: i for i, mode in enumerate(modes)}
    columns.append(
        ("mode", np.array([mode_index[str(r["mode"])] for r in records], dtype=_index_dtype(len(modes))))
    )
    button_bit = {button: 1 << i for i, button in enumerate(buttons)}
    masks = [sum(button_bit[str(b)] for b in set(record["buttons"])) for record in records]
    columns.append(("buttons", np.array(masks, dtype=_index_dtype(2 ** len(buttons)))))
    progress_header, progress_columns = _progress_columns([record["progress"] for record in records])
    columns += progress_columns
    header = {
        "n": n,
        "modes": modes,
        "buttons": buttons,
        "progress": progress_header,
        "columns": [[name, array.dtype.str, list(array.shape[1:])] for name, array in columns],
    }
    header_bytes = json.dumps(header, separators=(",", ":")).encode()
    body = b"".join(_shuffled(array) for _, array in columns)
    payload = struct.pack(">I", len(header_bytes)) + header_bytes + body
    return MAGIC + bytes([VERSION]) + zlib.compress(payload, ZLIB_LEVEL)


def decode_batch(blob: bytes) -> list[dict[str, Any]]:
    """The records of a blob made by :func:`encode_batch`."""
    header, columns = _unpacked(blob)
    with _corrupt_is_an_error():
        return _records(header, columns)


def decode_columns(blob: bytes) -> dict[str, np.ndarray]:
    """The records of a blob made by :func:`encode_batch` as one array per field, the
    batch's ticks along the first axis (``n`` of them), without a record made: what
    a reader of many ticks wants (the export writes ticks.csv from these).

    - ``tick`` int64, ``t`` float64 [s], ``axes`` float64 (n, 3): as stored, exact;
    - ``present``, ``success`` bool;
    - ``mode`` the mode names (a numpy str array);
    - ``buttons.<name>`` bool, one per button held in some record of the batch (a
      button without a column is held in none);
    - ``q``, ``qd`` float32 (n, 7), ``gripper``, ``gripper_command`` float32,
      ``pinch_pos`` float32 (n, 3), ``pinch_quat`` float32 (n, 4);
    - the progress: ``progress.<key>`` per key (bool, int64 or float32) when every
      record has the same keys with numbers or flags; otherwise ``progress``, an
      object array of each record's progress as :func:`decode_batch` gives it.

    Each array holds the same values as :func:`decode_batch`'s records."""
    header, columns = _unpacked(blob)
    with _corrupt_is_an_error():
        return _named_columns(header, columns)


def _unpacked(blob: bytes) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """A blob's header and its columns as stored (the one reader of the format)."""
    if not isinstance(blob, bytes | bytearray | memoryview):
        raise TickLogError(f"a tick-log batch is bytes, got {type(blob).__name__}")
    blob = bytes(blob)
    if blob[: len(MAGIC)] != MAGIC:
        raise TickLogError(f"not a tick-log batch: a batch starts with {MAGIC!r}, this one with {blob[:4]!r}")
    version = blob[len(MAGIC)] if len(blob) > len(MAGIC) else None
    if version != VERSION:
        raise TickLogError(
            f"tick-log batch version {version} is not known; this code reads version {VERSION}"
        )
    with _corrupt_is_an_error():
        payload = zlib.decompress(blob[len(MAGIC) + 1 :])
        (header_length,) = struct.unpack_from(">I", payload)
        header = json.loads(payload[4 : 4 + header_length])
        return header, _read_columns(header, payload[4 + header_length :])


@contextlib.contextmanager
def _corrupt_is_an_error() -> Iterator[None]:
    """What a damaged blob raises, as a TickLogError that says so."""
    try:
        yield
    except TickLogError:
        raise
    except (zlib.error, struct.error, ValueError, KeyError, TypeError, IndexError) as error:
        raise TickLogError(f"a corrupt tick-log batch (version {VERSION}): {error}") from None


class StoredBatch(Protocol):
    """What :func:`records_of` reads of a batch (a ``study.storage.tables.TickBatch`` row has it)."""

    seq: int
    first_tick: int
    n_ticks: int
    data: bytes


def records_of(batches: Iterable[StoredBatch]) -> list[dict[str, Any]]:
    """A trial's log from its stored batches (in any order), checked whole: batches
    0, 1, 2 ..., each beginning at the tick after the one before, with the ticks it
    says it holds. A gap is a TickLogError naming it, never a shorter log."""
    records: list[dict[str, Any]] = []
    for expected_seq, batch in enumerate(sorted(batches, key=lambda b: b.seq)):
        if batch.seq != expected_seq or batch.first_tick != len(records):
            raise TickLogError(
                f"the log is not whole: batch {batch.seq} begins at tick {batch.first_tick}, where batch"
                f" {expected_seq} at tick {len(records)} was due (a log is batches 0, 1, ... from tick 0)"
            )
        decoded = decode_batch(batch.data)
        last = batch.first_tick + batch.n_ticks - 1
        if [record["tick"] for record in decoded] != list(range(batch.first_tick, last + 1)):
            raise TickLogError(
                f"batch {batch.seq} does not hold the ticks {batch.first_tick} to {last} it names"
            )
        records += decoded
    return records


def events_of(records: Sequence[Record], previous: Record | None = None) -> list[dict[str, Any]]:
    """The trial's events in ``records`` (following ``previous``, the record before
    them, None at the trial's start): each change of mode ("mode_switch"), each
    change of the gripper command ("gripper") and the first tick of success
    ("success"). Each event: ``tick``, ``t`` [s], ``kind``, ``detail``."""
    events: list[dict[str, Any]] = []
    before = previous
    for record in records:
        if before is not None and record["mode"] != before["mode"]:
            events.append(_event(record, "mode_switch", {"from": before["mode"], "to": record["mode"]}))
        if before is not None and record["gripper_command"] != before["gripper_command"]:
            command = "close" if record["gripper_command"] > before["gripper_command"] else "open"
            events.append(_event(record, "gripper", {"command": command, "to": record["gripper_command"]}))
        if record["success"] and not (before is not None and before["success"]):
            events.append(_event(record, "success", {}))
        before = record
    return events


def _event(record: Record, kind: str, detail: dict[str, Any]) -> dict[str, Any]:
    return {"tick": int(record["tick"]), "t": float(record["t"]), "kind": kind, "detail": detail}


def _column(name: str, values: list[Any], dtype: str, shape: tuple[int, ...]) -> np.ndarray:
    if not values:
        return np.zeros(shape, dtype)
    try:
        array = np.asarray(values, dtype=np.float64 if dtype.endswith("f8") else None)
        if array.shape != shape:
            raise ValueError(f"shape {array.shape}, expected {shape}")
        if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
            raise ValueError("a value that is not finite")
        return array.astype(dtype)
    except (ValueError, TypeError) as error:
        raise TickLogError(f"field {name!r} cannot be stored: {error}") from None


def _index_dtype(count: int) -> str:
    """The smallest unsigned integer dtype holding values below ``count``."""
    for dtype in ("u1", "<u2", "<u4"):
        if count <= np.iinfo(dtype).max + 1:
            return dtype
    raise TickLogError(f"{count} distinct values do not fit a tick-log column (at most 2**32)")


def _progress_columns(progress: list[Any]) -> tuple[dict[str, Any], list[tuple[str, np.ndarray]]]:
    """Progress dicts as one column per key when every record has the same keys with
    numbers or booleans; anything else is kept whole as JSON in the header."""
    keys = sorted(progress[0]) if progress and isinstance(progress[0], Mapping) else []
    columns: list[tuple[str, np.ndarray]] = []
    kinds: dict[str, str] = {}
    uniform = all(isinstance(p, Mapping) and sorted(p) == keys for p in progress)
    for key in keys if uniform else []:
        values = [p[key] for p in progress]
        if all(isinstance(v, bool) for v in values):
            kinds[key], dtype = "bool", "u1"
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            kinds[key], dtype = "int", "<i8"
        elif all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            kinds[key], dtype = "float", "<f4"
        else:
            uniform = False
            break
        columns.append((f"progress.{key}", np.asarray(values).astype(dtype)))
    if not uniform:
        return {"json": _json_safe(progress)}, []
    return {"keys": kinds}, columns


def _json_safe(progress: list[Any]) -> list[Any]:
    try:
        return json.loads(json.dumps(progress))
    except (TypeError, ValueError) as error:
        raise TickLogError(f"field 'progress' cannot be stored: {error}") from None


def _shuffled(array: np.ndarray) -> bytes:
    """Component by component (a (n, k) column as k series), each series' bytes grouped
    by their place in the value."""
    n, k = array.shape[0], int(np.prod(array.shape[1:], dtype=np.int64))
    series = np.ascontiguousarray(array.reshape(n, k).T)  # (k, n)
    width = array.dtype.itemsize
    return series.view(np.uint8).reshape(series.shape[0], n, width).transpose(0, 2, 1).tobytes()


def _read_columns(header: Mapping[str, Any], body: bytes) -> dict[str, np.ndarray]:
    n = int(header["n"])
    layout = []
    planes = 0  # series of n bytes: a column's components times its bytes per value
    for name, dtype_str, shape in header["columns"]:
        dtype = np.dtype(dtype_str)
        components = math.prod(shape)
        if (planes + components * dtype.itemsize) * n > len(body):
            raise TickLogError(f"a corrupt tick-log batch: column {name!r} is cut short")
        layout.append((name, dtype, shape, planes, components * dtype.itemsize))
        planes += components * dtype.itemsize
    if planes * n != len(body):
        raise TickLogError(f"a corrupt tick-log batch: {len(body) - planes * n} bytes after its last column")
    # All the body's byte series at once, tick by tick: a tick's bytes of a column are
    # then its components one after the other, each value's bytes in order.
    by_tick = np.ascontiguousarray(np.frombuffer(body, dtype=np.uint8).reshape(planes, n).T)
    columns: dict[str, np.ndarray] = {}
    for name, dtype, shape, first, width in layout:
        columns[name] = by_tick[:, first : first + width].view(dtype).reshape(n, *shape)
    return columns


def _records(header: Mapping[str, Any], columns: Mapping[str, np.ndarray]) -> list[dict[str, Any]]:
    n = int(header["n"])
    modes, buttons = list(header["modes"]), list(header["buttons"])
    progress_header = header["progress"]
    if "json" in progress_header:
        progress = list(progress_header["json"])
    else:
        kinds = progress_header["keys"]
        converters = {"bool": bool, "int": int, "float": float}
        values = {
            key: [converters[kind](v) for v in columns[f"progress.{key}"].tolist()]
            for key, kind in kinds.items()
        }
        progress = [{key: values[key][i] for key in kinds} for i in range(n)]
    if len(progress) != n:
        raise TickLogError(f"a corrupt tick-log batch: {len(progress)} progress entries for {n} ticks")
    lists = {name: columns[name].tolist() for name in _NUMERIC_COLUMNS}
    mode_of = columns["mode"].tolist()
    masks = columns["buttons"].tolist()
    return [
        {
            "tick": lists["tick"][i],
            "t": lists["t"][i],
            "axes": lists["axes"][i],
            "buttons": [b for bit, b in enumerate(buttons) if masks[i] >> bit & 1],
            "present": bool(lists["present"][i]),
            "mode": modes[mode_of[i]],
            "q": lists["q"][i],
            "qd": lists["qd"][i],
            "gripper": lists["gripper"][i],
            "gripper_command": lists["gripper_command"][i],
            "pinch_pos": lists["pinch_pos"][i],
            "pinch_quat": lists["pinch_quat"][i],
            "success": bool(lists["success"][i]),
            "progress": progress[i],
        }
        for i in range(n)
    ]


def _named_columns(header: Mapping[str, Any], columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    n = int(header["n"])
    named: dict[str, np.ndarray] = {}
    for name, (dtype, shape) in _NUMERIC_COLUMNS.items():
        column = columns[name]
        if column.shape != (n, *shape) or column.dtype != np.dtype(dtype):
            raise TickLogError(f"a corrupt tick-log batch: column {name!r} is {column.dtype} {column.shape}")
        named[name] = column.astype(bool) if name in ("present", "success") else column
    modes = np.asarray(list(header["modes"]), dtype=str)
    named["mode"] = modes[columns["mode"]] if n else np.array([], dtype=str)
    masks = columns["buttons"]
    for bit, button in enumerate(header["buttons"]):
        named[f"buttons.{button}"] = (masks >> bit & 1).astype(bool)
    progress_header = header["progress"]
    if "json" in progress_header:
        progress = np.empty(len(progress_header["json"]), dtype=object)
        for i, value in enumerate(progress_header["json"]):
            progress[i] = value
        if len(progress) != n:
            raise TickLogError(f"a corrupt tick-log batch: {len(progress)} progress entries for {n} ticks")
        named["progress"] = progress
    else:
        for key, kind in progress_header["keys"].items():
            column = columns[f"progress.{key}"]
            named[f"progress.{key}"] = column.astype(bool) if kind == "bool" else column
    return named
