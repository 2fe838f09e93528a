"""A study's tick logs as rows of ``ticks.csv``, streamed: trial by trial, a page of
stored batches at a time (keyset paging on the batch number: each page is one
query, whatever the database and its driver), decoded, flattened and written, so
that only one page is ever in memory, never a whole log.

A record's fields become named columns (docs/export.md): the stick's ``axes`` as
``axis_x``, ``axis_y``, ``axis_twist``; each button held as ``button_<name>``
(1 or 0); ``q`` and ``qd`` as ``q1`` … ``q7``, ``qd1`` … ``qd7``; the pinch
point as ``pinch_x``, ``pinch_y``, ``pinch_z`` and its orientation as
``pinch_qw`` … ``pinch_qz``; each progress key the codebook knows as
``progress_<key>`` and any other as JSON in ``progress_other``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import IO, Any, NamedTuple

import numpy as np
import pandas as pd
from sqlmodel import Session, col, select

from study.export.cells import bool_cells, csv_text, float_cells, int_cells, quoted_text, text_cells
from study.export.codebook import BUTTONS, PROGRESS_KEYS, columns_of
from study.export.csv_files import frame_of, frame_of_columns, series_of, write_csv
from study.export.errors import ExportError
from study.export.frames import study_for_export
from study.storage.tables import Participant, TickBatch, Trial
from study.ticklog import TickLogError, decode_columns

FILE = "ticks.csv"
PAGE_BATCHES = 40
"""Stored batches read, decoded and written at a time: 40 batches of 0.25 s are 10 s
of trial, 1000 ticks (1.9 MB decoded; writing a page peaks at 4.7 MB, measured in
docs/export.md)."""
WRITE_ROWS = 1000
"""Rows made into text at a time (a page of batches of 1000 ticks, as the demo study
stores them, is written in parts: the cells of 1000 rows take about 1 MB)."""

_KNOWN_PROGRESS = tuple(key for key, *_ in PROGRESS_KEYS)
_COLUMNS = columns_of(FILE)
_BY_NAME = {column.name: column for column in _COLUMNS}
_AXES = ("axis_x", "axis_y", "axis_twist")
_JOINTS = range(1, 8)
_PINCH = ("pinch_x", "pinch_y", "pinch_z")
_QUATERNION = ("pinch_qw", "pinch_qx", "pinch_qy", "pinch_qz")


class LoggedTrial(NamedTuple):
    """A trial whose ticks are exported: its id, its participant's code, and the ticks
    to write (those of the batches that begin below ``ticks``; None: all stored)."""

    trial_id: int
    participant: str
    ticks: int | None = None


def study_trials(session: Session, study_id: int) -> list[LoggedTrial]:
    """Every trial of the study, in trials.csv's order, with every tick stored."""
    study = study_for_export(session, study_id)
    rows = session.exec(
        select(Trial.id, Participant.code)
        .join(Participant, col(Participant.id) == col(Trial.participant_id))
        .where(col(Participant.study_id) == study.id)
        .order_by(col(Participant.id), col(Trial.id))
    ).all()
    return [LoggedTrial(trial_id, code) for trial_id, code in rows if trial_id is not None]


def tick_frames(
    session: Session, trials: Iterable[LoggedTrial], *, page_batches: int = PAGE_BATCHES
) -> Iterator[pd.DataFrame]:
    """The ticks of ``trials`` as frames of ``ticks.csv``'s columns, one per page of
    stored batches, trial by trial, each trial's ticks in order."""
    for trial in trials:
        for page in batch_pages(session, trial, page_batches=page_batches):
            yield _frame(_page_columns(trial, page))


def write_ticks(
    session: Session, trials: Iterable[LoggedTrial], stream: IO[str], *, page_batches: int = PAGE_BATCHES
) -> int:
    """``ticks.csv`` of ``trials`` on ``stream`` (the header, then each page's rows as
    it is read); returns the number of rows. The text is what :func:`write_csv` writes
    of the pages' frames, byte for byte, made by numpy column by column
    (:mod:`study.export.cells`) rather than by pandas cell by cell."""
    write_csv(frame_of(FILE, []), FILE, stream)
    rows = 0
    for trial in trials:
        prefix = f"{trial.trial_id},{quoted_text(trial.participant)},"
        for page in batch_pages(session, trial, page_batches=page_batches):
            columns = _page_columns(trial, page)
            n = len(columns["tick"].values)
            for first in range(0, n, WRITE_ROWS):
                part = {
                    name: column.rows(slice(first, first + WRITE_ROWS)) for name, column in columns.items()
                }
                stream.write(csv_text(_cells(part), prefix))
            rows += n
    return rows


def batch_pages(
    session: Session, trial: LoggedTrial, *, page_batches: int = PAGE_BATCHES
) -> Iterator[list[tuple[int, bytes]]]:
    """The trial's stored batches to export, ``page_batches`` at a time, in order:
    (seq, blob) pairs, each page one query (keyset paging on the batch number)."""
    after_seq = -1
    while True:
        query = select(TickBatch.seq, TickBatch.data).where(
            col(TickBatch.trial_id) == trial.trial_id, col(TickBatch.seq) > after_seq
        )
        if trial.ticks is not None:
            query = query.where(col(TickBatch.first_tick) < trial.ticks)
        page = [
            (seq, data) for seq, data in session.exec(query.order_by(col(TickBatch.seq)).limit(page_batches))
        ]
        if not page:
            return
        after_seq = page[-1][0]
        yield page


class Values(NamedTuple):
    """A column of a page: its values (floats: NaN where missing; text: None where
    missing) and, for integers and booleans, where a cell is missing (None: nowhere)."""

    values: np.ndarray
    missing: np.ndarray | None = None

    def rows(self, part: slice) -> Values:
        """The column's ``part`` of the rows."""
        return Values(self.values[part], None if self.missing is None else self.missing[part])


def _page_columns(trial: LoggedTrial, page: Sequence[tuple[int, bytes]]) -> dict[str, Values]:
    """ticks.csv's columns of a page of stored batches, from the batches' arrays."""
    batches = [_decoded(trial.trial_id, seq, data) for seq, data in page]
    sizes = [len(batch["tick"]) for batch in batches]
    n = sum(sizes)

    def joined(field: str) -> np.ndarray:
        return np.concatenate([batch[field] for batch in batches])

    held = {
        key[len("buttons.") :]
        for batch in batches
        for key, column in batch.items()
        if key.startswith("buttons.") and column.any()
    }
    unknown = held - set(BUTTONS)
    if unknown:
        raise ExportError(
            f"trial {trial.trial_id}: unknown buttons {sorted(unknown)} in its log (known: {BUTTONS})"
        )
    axes = joined("axes")
    q, qd, pinch, quaternion = joined("q"), joined("qd"), joined("pinch_pos"), joined("pinch_quat")
    columns: dict[str, Values] = {
        "trial_id": Values(np.full(n, trial.trial_id, dtype=np.int64)),
        "participant": Values(np.full(n, trial.participant, dtype=object)),
        "tick": Values(joined("tick")),
        "t_s": Values(joined("t")),
        **{name: Values(axes[:, k]) for k, name in enumerate(_AXES)},
        **{
            f"button_{button}": Values(
                np.concatenate(
                    [
                        batch.get(f"buttons.{button}", np.zeros(size, bool))
                        for batch, size in zip(batches, sizes, strict=True)
                    ]
                )
            )
            for button in BUTTONS
        },
        "present": Values(joined("present")),
        "mode": Values(joined("mode")),
        **{f"q{j}": Values(q[:, j - 1]) for j in _JOINTS},
        **{f"qd{j}": Values(qd[:, j - 1]) for j in _JOINTS},
        "gripper": Values(joined("gripper")),
        "gripper_command": Values(joined("gripper_command")),
        **{name: Values(pinch[:, k]) for k, name in enumerate(_PINCH)},
        **{name: Values(quaternion[:, k]) for k, name in enumerate(_QUATERNION)},
        "success": Values(joined("success")),
    }
    for key, *_, kind in PROGRESS_KEYS:
        columns[f"progress_{key}"] = _progress_column(key, kind, batches, sizes)
    columns["progress_other"] = Values(_progress_other(batches, sizes))
    return columns


_NATIVE = {"number": np.dtype(np.float32), "boolean": np.dtype(bool), "integer": np.dtype(np.int64)}
"""The dtype a stored progress column has when it fits its codebook type as it is."""


def _progress_column(key: str, kind: str, batches: list[dict[str, np.ndarray]], sizes: list[int]) -> Values:
    """A known progress key's column: straight from the stored columns where each has the
    codebook's type; otherwise value by value, converted as :func:`frame_of_records` does."""
    name = f"progress.{key}"
    if not any(name in batch or "progress" in batch for batch in batches):
        n = sum(sizes)
        if kind == "number":
            return Values(np.full(n, np.nan, np.float32))
        return Values(np.zeros(n, _NATIVE[kind]), np.ones(n, bool))
    pieces: list[np.ndarray | None] = []
    by_value = False
    for batch in batches:
        stored = batch.get(f"progress.{key}")
        if "progress" in batch:
            by_value |= any(_progress(p).get(key) is not None for p in batch["progress"])
            pieces.append(None)
        elif stored is not None:
            by_value |= stored.dtype != _NATIVE[kind]
            pieces.append(stored)
        else:
            pieces.append(None)
    if by_value:
        objects: list[Any] = []
        for batch, piece, size in zip(batches, pieces, sizes, strict=True):
            if "progress" in batch:
                objects += [_progress(p).get(key) for p in batch["progress"]]
            else:
                objects += [None] * size if piece is None else piece.tolist()
        series = series_of(objects, _BY_NAME[f"progress_{key}"])
        if kind == "number":
            return Values(series.to_numpy(np.float32))
        missing = series.isna().to_numpy()
        filled = series.fillna(False if kind == "boolean" else 0)
        return Values(filled.to_numpy(bool if kind == "boolean" else np.int64), missing)
    blank = np.float32(np.nan) if kind == "number" else 0
    joined = (
        np.concatenate(
            [
                np.full(size, blank, _NATIVE[kind]) if piece is None else piece
                for piece, size in zip(pieces, sizes, strict=True)
            ]
        )
        if batches
        else np.zeros(0, _NATIVE[kind])
    )
    if kind == "number":
        return Values(joined)
    missing = (
        np.concatenate([np.full(size, piece is None) for piece, size in zip(pieces, sizes, strict=True)])
        if batches
        else np.zeros(0, bool)
    )
    return Values(joined, missing)


def _progress_other(batches: list[dict[str, np.ndarray]], sizes: list[int]) -> np.ndarray:
    """progress_other: the keys the codebook does not know, as JSON (None: none)."""
    cells: list[str | None] = []
    for batch, size in zip(batches, sizes, strict=True):
        if "progress" in batch:
            others = [
                {k: v for k, v in _progress(p).items() if k not in _KNOWN_PROGRESS} for p in batch["progress"]
            ]
        else:
            unknown = {
                k[len("progress.") :]: c.tolist()
                for k, c in batch.items()
                if k.startswith("progress.") and k[len("progress.") :] not in _KNOWN_PROGRESS
            }
            if not unknown:
                cells += [None] * size
                continue
            others = [{k: values[i] for k, values in unknown.items()} for i in range(size)]
        cells += [json.dumps(o, sort_keys=True) if o else None for o in others]
    out = np.empty(len(cells), dtype=object)
    out[:] = cells
    return out


def _frame(columns: Mapping[str, Values]) -> pd.DataFrame:
    """The frame of a page's columns (the codebook's dtypes)."""
    values: dict[str, Any] = {}
    for column in _COLUMNS:
        value, missing = columns[column.name]
        if column.type == "integer":
            values[column.name] = pd.arrays.IntegerArray(
                value.astype(np.int64), np.zeros(len(value), bool) if missing is None else missing
            )
        elif column.type == "boolean":
            values[column.name] = pd.arrays.BooleanArray(
                value.astype(bool), np.zeros(len(value), bool) if missing is None else missing
            )
        else:
            values[column.name] = value
    return frame_of_columns(FILE, values)


def _cells(columns: Mapping[str, Values]) -> list[np.ndarray]:
    """Each column's cells after the first two (trial_id and participant, which are the
    rows' prefix), float columns formatted together by width (one call per dtype)."""
    named = _COLUMNS[2:]
    floats: dict[np.dtype, list[str]] = {}
    for column in named:
        if column.type == "number":
            value = columns[column.name].values
            if not np.isnan(value).all():
                floats.setdefault(value.dtype, []).append(column.name)
    formatted: dict[str, np.ndarray] = {}
    for names in floats.values():
        n = len(columns[names[0]].values)
        together = float_cells(np.concatenate([columns[name].values for name in names]))
        for number, name in enumerate(names):
            formatted[name] = together[number * n : (number + 1) * n]
    cells = []
    for column in named:
        value, missing = columns[column.name]
        if column.type == "number":
            cells.append(formatted.get(column.name, np.zeros((len(value), 0), np.uint8)))
        elif column.type == "integer":
            cells.append(int_cells(value, missing))
        elif column.type == "boolean":
            cells.append(bool_cells(value, missing))
        else:
            cells.append(text_cells(value))
    return cells


def _decoded(trial_id: int, seq: int, data: bytes) -> dict[str, np.ndarray]:
    try:
        return decode_columns(data)
    except TickLogError as error:
        raise ExportError(f"trial {trial_id}: stored tick batch {seq} cannot be read: {error}") from None


def frame_of_records(trial_id: int, participant: str, records: list[dict[str, Any]]) -> pd.DataFrame:
    """ticks.csv's rows of decoded records (:func:`study.ticklog.decode_batch`'s), built
    record by record: the plain definition of the columns, which the tests and
    benchmarks/export_ticks.py hold the column-wise pages to. Not used to export: it is
    many times slower."""
    n = len(records)

    def vectors(field: str, names: Sequence[str], dtype: type) -> dict[str, np.ndarray]:
        array: np.ndarray = np.array([record[field] for record in records], dtype=dtype).reshape(
            n, len(names)
        )
        return {name: array[:, k] for k, name in enumerate(names)}

    def scalars(field: str) -> list[Any]:
        return [record[field] for record in records]

    held = [set(record["buttons"]) for record in records]
    unknown = set().union(*held) - set(BUTTONS)
    if unknown:
        raise ExportError(
            f"trial {trial_id}: unknown buttons {sorted(unknown)} in its log (known: {BUTTONS})"
        )
    progress = [_progress(record["progress"]) for record in records]
    other = [{key: value for key, value in p.items() if key not in _KNOWN_PROGRESS} for p in progress]
    return frame_of_columns(
        FILE,
        {
            "trial_id": [trial_id] * n,
            "participant": [participant] * n,
            "tick": scalars("tick"),
            "t_s": np.array(scalars("t"), dtype=np.float64),
            **vectors("axes", _AXES, np.float64),
            **{f"button_{button}": [button in buttons for buttons in held] for button in BUTTONS},
            "present": scalars("present"),
            "mode": scalars("mode"),
            **vectors("q", [f"q{j}" for j in _JOINTS], np.float32),
            **vectors("qd", [f"qd{j}" for j in _JOINTS], np.float32),
            "gripper": np.array(scalars("gripper"), dtype=np.float32),
            "gripper_command": np.array(scalars("gripper_command"), dtype=np.float32),
            **vectors("pinch_pos", _PINCH, np.float32),
            **vectors("pinch_quat", _QUATERNION, np.float32),
            "success": scalars("success"),
            **{f"progress_{key}": [p.get(key) for p in progress] for key in _KNOWN_PROGRESS},
            "progress_other": [json.dumps(o, sort_keys=True) if o else None for o in other],
        },
    )


def _progress(value: Any) -> Mapping[str, Any]:
    """A record's progress as a mapping (a task reports an object; anything else is kept under "value")."""
    return value if isinstance(value, Mapping) else {"value": value}
