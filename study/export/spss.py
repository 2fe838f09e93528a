"""spss.sps: SPSS syntax (PSPP reads it too) that reads each CSV file of a bundle with
the codebook's types, labels every variable with its meaning and unit, and saves it
as an SPSS data file beside it (``trials.csv`` → ``trials.sav``).

Run it from the bundle's folder (SPSS: File > Open > Syntax, then Run All, with the
folder as the working directory; PSPP: ``pspp spss.sps`` in the folder). Types:
integers F20.0 (``seed``, up to 19 digits, as text: SPSS numbers keep 15 to 16),
numbers F40.16, booleans F1.0 labelled 0 false / 1 true, times and text as strings.
"""

from __future__ import annotations

from study.export.codebook import CODEBOOK, FILES, Column

TEXT_WIDTH = 255
"""Characters kept of a text cell (codes, names, keys, labels)."""
LONG_TEXT_WIDTH = 4000
"""Characters kept of a free or JSON text cell (:data:`LONG_TEXT`)."""
LONG_TEXT = {"mapping", "scene_options", "outcome_reason", "progress_other", "meaning", "allowed_values"}
AS_TEXT = {"seed"}
"""Integers too long for SPSS's numbers (up to 19 digits), read as text."""
LABEL_CHARS = 250
"""SPSS keeps 256 bytes of a variable label."""


def _format(column: Column) -> str:
    if column.name in AS_TEXT:
        return "A20"
    if column.type == "integer":
        return "F20.0"
    if column.type == "number":
        return "F40.16"
    if column.type == "boolean":
        return "F1.0"
    if column.type == "datetime":
        return "A20"
    return f"A{LONG_TEXT_WIDTH if column.name in LONG_TEXT else TEXT_WIDTH}"


def _quoted(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def _label(column: Column) -> str:
    unit = f" [{column.unit}]" if column.unit else ""
    text = f"{column.meaning}{unit}"
    return _quoted(text if len(text) <= LABEL_CHARS else text[: LABEL_CHARS - 1] + "…")


def _file_syntax(file: str) -> str:
    columns = [column for column in CODEBOOK if column.file == file]
    variables = "\n".join(f"  {column.name} {_format(column)}" for column in columns)
    labels = "\n".join(f"  {column.name} {_label(column)}" for column in columns)
    booleans = " ".join(column.name for column in columns if column.type == "boolean")
    value_labels = f"VALUE LABELS {booleans} 0 'false' 1 'true'.\n" if booleans else ""
    stem = file.removesuffix(".csv")
    return (
        f"* {file}.\n"
        f"GET DATA /TYPE=TXT /FILE='{file}' /ENCODING='UTF-8' /ARRANGEMENT=DELIMITED /DELCASE=LINE\n"
        f'  /FIRSTCASE=2 /DELIMITERS="," /QUALIFIER=\'"\'\n'
        f"  /VARIABLES=\n{variables}.\n"
        f"VARIABLE LABELS\n{labels}.\n"
        f"{value_labels}"
        f"SAVE OUTFILE='{stem}.sav'.\n"
    )


def spss_syntax() -> str:
    """The syntax of spss.sps for every CSV file of a bundle (ticks.csv last: it is large)."""
    files = [file for file in FILES if file != "ticks.csv"] + ["ticks.csv"]
    head = (
        "* Reads each CSV file of this Point and Go export with the codebook's types\n"
        "* and saves it as an SPSS data file beside it. Run it from the bundle's folder.\n"
        "* Times are text (ISO 8601 UTC); seed is text (up to 19 digits).\n"
        "SET DECIMAL=DOT.\n"
    )
    return head + "\n".join(_file_syntax(file) for file in files)
