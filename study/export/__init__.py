"""A study's data for analysis: pandas frames (:func:`frames`), and the export bundle
(:func:`write_bundle`, :func:`write_zip`): participants.csv, trials.csv, tlx.csv,
likert.csv, rankings.csv, ticks.csv (streamed), codebook.csv, study.json and
README.txt. The codebook (:mod:`study.export.codebook`) is the one source of every
file's columns; docs/export.md describes the bundle."""

from study.export.bundle import BUNDLE_FILES, Bundle, write_bundle, write_zip
from study.export.codebook import CODEBOOK, FILES, columns_of
from study.export.csv_files import read_csv
from study.export.errors import ExportError
from study.export.frames import FRAMES, frames
from study.export.ticks import LoggedTrial, study_trials, tick_frames

__all__ = [
    "BUNDLE_FILES",
    "CODEBOOK",
    "FILES",
    "FRAMES",
    "Bundle",
    "ExportError",
    "LoggedTrial",
    "columns_of",
    "frames",
    "read_csv",
    "study_trials",
    "tick_frames",
    "write_bundle",
    "write_zip",
]
