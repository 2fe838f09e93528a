"""A study's export bundle: its CSV files, the codebook, study.json and README.txt,
written to a folder or into a zip file.

The frames are read first, in one go; the ticks of the trials they hold are then
streamed (:mod:`study.export.ticks`), up to the ticks counted in trials.csv, so
the files agree even while a trial is still being recorded. A folder is written
whole or not at all: the files go to a hidden folder beside it, renamed into place
at the end.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import IO, Any

import pandas as pd
from sqlmodel import Session

from study.export.codebook import BOOLEAN_VALUES, CODEBOOK, DATETIME_VALUES, JOINED, TIME_FORMAT
from study.export.csv_files import ENCODING, frame_of, write_csv
from study.export.errors import ExportError
from study.export.frames import FRAMES, frames, study_for_export
from study.export.spss import spss_syntax
from study.export.ticks import LoggedTrial, write_ticks
from study.storage.tables import Study, utc_now

AUDIT_ACTION = "export.download"
"""The audit log's action for an export, downloaded or written by the command line."""
STUDY_JSON = "study.json"
README = "README.txt"
SPSS_SYNTAX = "spss.sps"
BUNDLE_FILES = (
    *(f"{name}.csv" for name in FRAMES),
    "ticks.csv",
    "codebook.csv",
    STUDY_JSON,
    SPSS_SYNTAX,
    README,
)
"""Every file of a bundle, in the order written."""


@dataclass(frozen=True)
class Bundle:
    """What was exported: the study, when, and the rows of each CSV file."""

    study_id: int
    exported_at: datetime
    rows: dict[str, int] = field(default_factory=dict)

    def audit_after(self, via: str) -> dict[str, Any]:
        """What the export's audit entry records: how it was made (``via``: "cli",
        "download"), when, and the rows of each file."""
        return {"via": via, "exported_at": _time(self.exported_at), "rows": dict(self.rows)}


Writer = Callable[[str, Callable[[IO[str]], object]], None]
"""Writes one file of the bundle: its name, and what writes its text on a stream."""


def write_bundle(session: Session, study_id: int, out_dir: Path | str) -> Bundle:
    """The bundle of study ``study_id`` in the folder ``out_dir`` (made if missing; an
    existing one must be empty). On an error nothing is left in ``out_dir``."""
    target = Path(out_dir)
    study_for_export(session, study_id)
    if target.exists() and (not target.is_dir() or any(target.iterdir())):
        raise ExportError(f"{target} is not an empty folder: give a new or empty folder for the export")
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:

        def to_file(name: str, write: Callable[[IO[str]], object]) -> None:
            with open(staging / name, "w", encoding=ENCODING, newline="") as stream:
                write(stream)

        bundle = _write(session, study_id, to_file)
        if target.exists():
            target.rmdir()
        os.replace(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return bundle


def write_zip(session: Session, study_id: int, out: IO[bytes]) -> Bundle:
    """The bundle of study ``study_id`` as a zip file on ``out`` (a binary file open
    for writing, seekable or not), the files in one folder named after the study;
    ticks.csv is compressed as it is streamed in, never held whole."""
    study = study_for_export(session, study_id)
    folder = f"study-{study.id}"
    written = utc_now().timetuple()[:6]  # each file's date in the zip (UTC), not zipfile's 1980
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as archive:

        def to_zip(name: str, write: Callable[[IO[str]], object]) -> None:
            entry = zipfile.ZipInfo(f"{folder}/{name}", date_time=written)
            entry.compress_type = zipfile.ZIP_DEFLATED
            raw = archive.open(entry, "w", force_zip64=True)
            with io.TextIOWrapper(raw, encoding=ENCODING, newline="") as stream:
                write(stream)

        return _write(session, study_id, to_zip)


def _write(session: Session, study_id: int, write_file: Writer) -> Bundle:
    study = study_for_export(session, study_id)
    exported_at = utc_now()
    tables = frames(session, study_id)
    rows: dict[str, int] = {}
    for name, frame in tables.items():
        write_file(f"{name}.csv", _frame_writer(frame, f"{name}.csv"))
        rows[f"{name}.csv"] = len(frame)
    trials = [
        LoggedTrial(int(row.trial_id), str(row.participant), int(row.ticks_logged))
        for row in tables["trials"].itertuples(index=False)
    ]

    def ticks(stream: IO[str]) -> None:
        rows["ticks.csv"] = write_ticks(session, trials, stream)

    write_file("ticks.csv", ticks)
    codebook = codebook_frame()
    write_file("codebook.csv", _frame_writer(codebook, "codebook.csv"))
    rows["codebook.csv"] = len(codebook)
    bundle = Bundle(study_id, exported_at, rows)
    description = study_description(study, bundle)
    write_file(
        STUDY_JSON, lambda stream: stream.write(json.dumps(description, indent=2, ensure_ascii=False) + "\n")
    )
    write_file(SPSS_SYNTAX, lambda stream: stream.write(spss_syntax()))
    write_file(README, lambda stream: stream.write(readme(study, bundle)))
    return bundle


def _frame_writer(frame: pd.DataFrame, file: str) -> Callable[[IO[str]], None]:
    return lambda stream: write_csv(frame, file, stream)


def codebook_frame() -> pd.DataFrame:
    """The codebook as the frame of ``codebook.csv``."""
    return frame_of(
        "codebook.csv",
        [
            {
                "file": column.file,
                "column": column.name,
                "meaning": column.meaning,
                "unit": column.unit or None,
                "type": column.type,
                "allowed_values": column.allowed or None,
            }
            for column in CODEBOOK
        ],
    )


def _time(moment: datetime | None) -> str | None:
    return None if moment is None else moment.strftime(TIME_FORMAT)


def study_description(study: Study, bundle: Bundle) -> dict[str, Any]:
    """study.json: the study, its protocol and settings as stored, and the export."""
    return {
        "study_id": study.id,
        "name": study.name,
        "preset": study.preset,
        "preset_version": study.preset_version,
        "demo": study.demo,
        "seed": study.seed,
        "created_at": _time(study.created_at),
        "closed_at": _time(study.closed_at),
        "exported_at": _time(bundle.exported_at),
        "settings": study.settings,
        "protocol": study.protocol,
        "files": {name: {"rows": count} for name, count in bundle.rows.items()},
        "format": {
            "encoding": "UTF-8, no byte-order mark",
            "times": DATETIME_VALUES,
            "booleans": BOOLEAN_VALUES,
            "missing": "an empty cell",
            "lists": f"joined by {JOINED!r}",
        },
    }


def readme(study: Study, bundle: Bundle) -> str:
    """README.txt: what the bundle holds and how to read it."""
    counts = "\n".join(f"  {name:<16} {count:>9} rows" for name, count in bundle.rows.items())
    demo = "\nThis is a DEMO study: its participants are simulated.\n" if study.demo else ""
    return f"""Point and Go study export
=========================

Study {study.id}: {study.name}
Preset {study.preset}, version {study.preset_version}
Exported {_time(bundle.exported_at)}
{demo}
Files (codebook.csv describes every column of every file):
{counts}
  study.json       the study's protocol and settings as stored, and this export
  spss.sps         SPSS (or PSPP) syntax that reads every CSV file with its types and
                   labels and saves it as a .sav file: run it from this folder

One header row, no index column, a comma between cells, UTF-8. Missing values
are empty cells; booleans are 1 (true) and 0 (false); times are ISO 8601 in UTC
to the second (YYYY-MM-DDTHH:MM:SSZ). A text cell that begins with =, +, -, @, a
tab, a carriage return or ' has one ' put before it, so that no spreadsheet runs
it as a formula: drop that one ' to read the text back (codebook.csv, type).
System names are the real ones: do not show these files to participants.

pandas:  pd.read_csv("trials.csv", keep_default_na=False, na_values=[""])
R:       read.csv("trials.csv", na.strings = "", encoding = "UTF-8")
SPSS:    run spss.sps from this folder (it makes one .sav file per CSV file)
(Read the seed column as text in R and SPSS: it has up to 19 digits.)
"""
