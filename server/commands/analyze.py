"""`pointandgo analyze --study ID --out DIR`: a study's statistics and plots
(docs/analysis.md), from the database of the settings (migrated to the newest schema
first, like every study command), written to a folder. `--bundle PATH` analyses an
export bundle instead (its folder or its zip), with no database: a lab can analyse an
exported study on any machine."""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, TYPE_CHECKING, Annotated

import pandas as pd
import typer
from sqlmodel import Session

from server.settings import Settings
from study.analysis.layout import reduction_sentences
from study.analysis.options import CORRECTIONS, DEFAULT_CORRECTION, DEFAULT_SE, SE_UNITS, Options
from study.errors import StudyError
from study.export import FRAMES, frames, read_csv
from study.export.bundle import STUDY_JSON
from study.export.errors import ExportError
from study.export.frames import study_for_export
from study.protocol.presets import Preset
from study.storage.database import make_engine, upgrade

if TYPE_CHECKING:
    from study.analysis import Analysis


def analyze_command(
    out: Annotated[
        Path,
        typer.Option(
            "--out", help="The folder to write in (made if needed; files of the same name replaced)."
        ),
    ],
    study: Annotated[
        int | None,
        typer.Option("--study", help="The study's id in the database (see pointandgo study list)."),
    ] = None,
    bundle: Annotated[
        Path | None,
        typer.Option("--bundle", help="An export bundle (pointandgo export's folder, or the zip) instead."),
    ] = None,
    correction: Annotated[
        str,
        typer.Option(
            "--correction",
            help=f"The post-hoc and Likert tests' correction over a family of pairs: "
            f"{' | '.join(CORRECTIONS)} "
            "(the paper names none).",
        ),
    ] = DEFAULT_CORRECTION,
    se: Annotated[
        str,
        typer.Option(
            "--se",
            help=f"Table II's standard error: {' | '.join(SE_UNITS)} (participants: over their means; "
            "pooled: over every trial or block, the reading that reproduces the paper's standard errors).",
        ),
    ] = DEFAULT_SE,
) -> None:
    """Write a study's results to a folder: table2.csv and table2.md (the paper's Table II),
    reductions.csv, anova.csv, posthoc.csv, wilcoxon.csv, left_out.csv, trials_used.csv,
    table1.csv and table1.md (ablation presets), summary.md, and the figures as PNG and
    SVG. Real system names: the experimenter's view."""
    from study.analysis import analyze, write  # pingouin and matplotlib: only when analysing

    if (study is None) == (bundle is None):
        typer.echo(
            "error: give --study ID (a study in the database) or --bundle PATH (an export), one", err=True
        )
        raise typer.Exit(code=2)
    try:
        options = Options(correction=correction, se=se)
        data, preset = _from_bundle(bundle) if bundle is not None else _from_database(study)
    except StudyError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    analysis = analyze(data, preset=preset, options=options)
    written = write(analysis, out)
    for line in summary_lines(analysis):
        typer.echo(line)
    typer.echo(
        f"{bundle if bundle is not None else f'study {study}'} analysed: {len(written)} files in {out}"
    )


def _from_database(study_id: int | None) -> tuple[dict[str, pd.DataFrame], Preset]:
    assert study_id is not None
    settings = Settings()
    upgrade(settings.database_url)
    engine = make_engine(settings.database_url)
    try:
        with Session(engine) as session:
            stored = study_for_export(session, study_id)
            return frames(session, study_id), Preset.from_protocol(stored.protocol)
    finally:
        engine.dispose()


def _from_bundle(path: Path) -> tuple[dict[str, pd.DataFrame], Preset]:
    """The frames and the stored protocol of an export bundle: a folder, or a zip
    holding one."""
    if path.is_dir():
        return _read_bundle(lambda name: (path / name).open(encoding="utf-8"), str(path))
    if not zipfile.is_zipfile(path):
        raise ExportError(f"{path} is neither an export's folder nor its zip")
    with zipfile.ZipFile(path) as archive:
        found = [name for name in archive.namelist() if name.rsplit("/", 1)[-1] == STUDY_JSON]
        if len(found) != 1:
            raise ExportError(f"{path}: not an export bundle (it holds {len(found)} {STUDY_JSON})")
        folder = found[0].removesuffix(STUDY_JSON)
        return _read_bundle(
            lambda name: io.TextIOWrapper(archive.open(f"{folder}{name}"), encoding="utf-8"), str(path)
        )


def _read_bundle(open_file: Callable[[str], IO[str]], source: str) -> tuple[dict[str, pd.DataFrame], Preset]:
    try:
        with open_file(STUDY_JSON) as stream:
            protocol = json.load(stream)["protocol"]
        data = {}
        for name in FRAMES:
            with open_file(f"{name}.csv") as stream:
                data[name] = read_csv(stream, f"{name}.csv")
    except (OSError, KeyError, json.JSONDecodeError) as error:
        raise ExportError(f"{source}: not a readable export bundle ({error})") from None
    return data, Preset.from_protocol(protocol)


def summary_lines(analysis: Analysis) -> list[str]:
    """What the experimenter reads first: who counted, the reductions, what was left out."""
    lines = []
    for key, cells in analysis.cells.items():
        lines.append(f"{key}: {_participants(len(cells.participants))} with every cell")
    lines += [f"{sentence}." for sentence in reduction_sentences(analysis.reductions)]
    left = analysis.left_out["participant"].nunique()
    if left:
        lines.append(f"left out of at least one analysis: {_participants(left)} (left_out.csv says why)")
    lines += [f"note: {note}" for note in analysis.notes]
    return lines


def _participants(n: int) -> str:
    return f"{n} participant{'' if n == 1 else 's'}"
