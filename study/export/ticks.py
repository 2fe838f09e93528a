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

from study.export.codebook import BUTTONS, PROGRESS_KEYS
from study.export.csv_files import frame_of, frame_of_columns, write_csv
from study.export.errors import ExportError
from study.export.frames import study_for_export
from study.storage.tables import Participant, TickBatch, Trial
from study.ticklog import TickLogError, decode_batch

FILE = "ticks.csv"
PAGE_BATCHES = 40
"""Stored batches read, decoded and written at a time: 40 batches of 0.25 s are 10 s
of trial, 1000 ticks (1.9 MB decoded; writing a page peaks at 4.7 MB, measured in
docs/export.md)."""

_KNOWN_PROGRESS = tuple(key for key, *_ in PROGRESS_KEYS)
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
        yield from _trial_frames(session, trial, page_batches)


def write_ticks(
    session: Session, trials: Iterable[LoggedTrial], stream: IO[str], *, page_batches: int = PAGE_BATCHES
) -> int:
    """``ticks.csv`` of ``trials`` on ``stream`` (the header, then each page's rows as
    it is read); returns the number of rows."""
    write_csv(frame_of(FILE, []), FILE, stream)
    rows = 0
    for frame in tick_frames(session, trials, page_batches=page_batches):
        write_csv(frame, FILE, stream, header=False)
        rows += len(frame)
    return rows


def _trial_frames(session: Session, trial: LoggedTrial, page_batches: int) -> Iterator[pd.DataFrame]:
    trial_id, code, ticks = trial
    after_seq = -1
    while True:
        query = select(TickBatch.seq, TickBatch.data).where(
            col(TickBatch.trial_id) == trial_id, col(TickBatch.seq) > after_seq
        )
        if ticks is not None:
            query = query.where(col(TickBatch.first_tick) < ticks)
        page = session.exec(query.order_by(col(TickBatch.seq)).limit(page_batches)).all()
        if not page:
            return
        records = [record for seq, data in page for record in _decoded(trial_id, seq, data)]
        after_seq = page[-1][0]
        del page
        yield _frame(trial_id, code, records)


def _decoded(trial_id: int, seq: int, data: bytes) -> list[dict[str, Any]]:
    try:
        return decode_batch(data)
    except TickLogError as error:
        raise ExportError(f"trial {trial_id}: stored tick batch {seq} cannot be read: {error}") from None


def _frame(trial_id: int, code: str, records: list[dict[str, Any]]) -> pd.DataFrame:
    """The rows of ``records``, built column by column."""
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
            "participant": [code] * n,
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
