"""Frames made from the codebook's columns, and CSV files written and read with its types.

A frame's columns are exactly the codebook's for its file, in its order, with the
pandas dtype of each column's type (:data:`PANDAS_DTYPES`). A CSV file is UTF-8
(no byte-order mark), one header row, no index column, ``\\n`` line ends, a comma
between cells and double quotes where a cell needs them; missing values are empty
cells, booleans 1 and 0, times ISO 8601 UTC to the second. A text cell that a
spreadsheet would run as a formula is written with a leading quote, which
:func:`read_csv` drops again (:mod:`study.export.formulas`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
import pandas as pd

from study.export.codebook import TIME_FORMAT, Column, columns_of, names_of
from study.export.formulas import FORMULA_STARTS, QUOTE

PANDAS_DTYPES = {
    "integer": "Int64",
    "number": "float64",
    "text": "str",
    "boolean": "boolean",
    "datetime": "datetime64[us, UTC]",
}
"""The pandas dtype of each codebook type: nullable integers and booleans (a missing
value stays missing), aware UTC times."""

ENCODING = "utf-8"


def dtype_of(column: Column) -> str:
    """The pandas dtype of ``column`` in a frame (float32 columns keep their precision)."""
    return "float32" if column.float32 else PANDAS_DTYPES[column.type]


def frame_of(file: str, rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """A frame of ``file``'s columns from ``rows`` (each with exactly those keys)."""
    names = names_of(file)
    for row in rows:
        if list(row) != names:
            extra, missing = sorted(set(row) - set(names)), [n for n in names if n not in row]
            raise ValueError(f"a row of {file} has columns the codebook lacks {extra}, or lacks {missing}")
    return frame_of_columns(file, {name: [row[name] for row in rows] for name in names})


def frame_of_columns(file: str, values: Mapping[str, Sequence[Any] | np.ndarray]) -> pd.DataFrame:
    """A frame of ``file``'s columns from ``values``: each column's values, by name."""
    columns = columns_of(file)
    names = [column.name for column in columns]
    if list(values) != names:
        raise ValueError(f"{file} has the columns {names}, in this order; got {list(values)}")
    return pd.DataFrame({column.name: series_of(values[column.name], column) for column in columns})


def series_of(values: Sequence[Any] | np.ndarray, column: Column) -> pd.Series:
    """``values`` as a series of ``column``'s dtype (float32 where the codebook says so)."""
    if column.float32:
        if isinstance(values, np.ndarray):
            return pd.Series(values.astype(np.float32, copy=False))
        return pd.Series(np.array([np.nan if v is None else v for v in values], dtype=np.float32))
    return pd.Series(values, dtype=PANDAS_DTYPES[column.type])


def write_csv(frame: pd.DataFrame, file: str, stream: IO[str], *, header: bool = True) -> None:
    """``frame`` (the columns of ``file``) as CSV text on ``stream``; ``header`` False
    appends rows to a file already begun."""
    names = names_of(file)
    if list(frame.columns) != names:
        raise ValueError(
            f"a frame of {file} must have the codebook's columns {names}, got {list(frame.columns)}"
        )
    written = frame.astype({name: "Int8" for name in names if frame[name].dtype == "boolean"})
    for column in columns_of(file):
        if column.type == "text":
            written[column.name] = _neutralised(written[column.name])
    written.to_csv(stream, index=False, header=header, date_format=TIME_FORMAT, lineterminator="\n")


def read_csv(path: Path | str | IO[str], file: str) -> pd.DataFrame:
    """A bundle's CSV file read back with the codebook's types (as :func:`frame_of`
    makes them; times to the second). Only an empty cell is missing: text such as
    "NA" or "none" stays text."""
    columns = columns_of(file)
    readers = {
        column.name: "Int8" if column.type == "boolean" else PANDAS_DTYPES[column.type]
        for column in columns
        if column.type != "datetime"
    }
    frame = pd.read_csv(path, dtype=readers, keep_default_na=False, na_values=[""], encoding=ENCODING)
    names = [column.name for column in columns]
    if list(frame.columns) != names:
        raise ValueError(f"{file} has the columns {list(frame.columns)}; the codebook's are {names}")
    for column in columns:
        if column.type == "boolean":
            frame[column.name] = frame[column.name].astype("boolean")
        elif column.type == "datetime":
            frame[column.name] = pd.to_datetime(frame[column.name], format=TIME_FORMAT, utc=True).astype(
                PANDAS_DTYPES["datetime"]
            )
        elif column.float32:
            frame[column.name] = frame[column.name].astype("float32")
        elif column.type == "text":
            frame[column.name] = _restored(frame[column.name])
    return frame


def _neutralised(texts: pd.Series) -> pd.Series:
    """:func:`study.export.formulas.neutralised` of every cell (missing ones stay missing)."""
    starts = texts.str.startswith((*FORMULA_STARTS, QUOTE)).fillna(False).astype(bool)
    return texts.where(~starts, QUOTE + texts)


def _restored(texts: pd.Series) -> pd.Series:
    """:func:`study.export.formulas.restored` of every cell."""
    return texts.str.removeprefix(QUOTE)
