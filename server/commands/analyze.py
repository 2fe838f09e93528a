"""`pointandgo analyze --study ID --out DIR`: a study's statistics and plots
(docs/analysis.md), from the database of the settings (migrated to the newest schema
first, like every study command), written to a folder."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from sqlmodel import Session

from server.settings import Settings
from study.analysis.layout import reduction_sentences
from study.errors import StudyError
from study.export import frames
from study.export.frames import study_for_export
from study.protocol.presets import Preset
from study.storage.database import make_engine, upgrade

if TYPE_CHECKING:
    from study.analysis import Analysis


def analyze_command(
    study: Annotated[int, typer.Option("--study", help="The study's id (see pointandgo study list).")],
    out: Annotated[
        Path,
        typer.Option(
            "--out", help="The folder to write in (made if needed; files of the same name replaced)."
        ),
    ],
) -> None:
    """Write a study's results to a folder: table2.csv and table2.md (the paper's Table II),
    reductions.csv, anova.csv, posthoc.csv, wilcoxon.csv, left_out.csv, trials_used.csv,
    table1.csv and table1.md (ablation presets), summary.md, and the figures as PNG and
    SVG. Real system names: the experimenter's view."""
    from study.analysis import analyze, write  # pingouin and matplotlib: only when analysing

    settings = Settings()
    try:
        upgrade(settings.database_url)
        engine = make_engine(settings.database_url)
        try:
            with Session(engine) as session:
                stored = study_for_export(session, study)
                analysis = analyze(frames(session, study), preset=Preset.from_protocol(stored.protocol))
        finally:
            engine.dispose()
    except StudyError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    written = write(analysis, out)
    for line in summary_lines(analysis):
        typer.echo(line)
    typer.echo(f"study {study} analysed: {len(written)} files in {out}")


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
