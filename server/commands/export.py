"""`pointandgo export --study ID --out DIR`: a study's export bundle (docs/export.md),
written to a folder, from the database of the settings (migrated to the newest
schema first, like every study command). The export is audited (``export.download``,
actor "cli:<user>"): it takes the study's data out of the server."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from sqlmodel import Session

from server.settings import Settings
from study.accounts.audit import cli_actor, record
from study.errors import StudyError
from study.storage.database import make_engine, upgrade


def export(
    study: Annotated[int, typer.Option("--study", help="The study's id (see pointandgo study list).")],
    out: Annotated[
        Path,
        typer.Option("--out", help="The folder to write the bundle in: a new one, or an empty one."),
    ],
) -> None:
    """Write a study's export bundle to a folder: participants.csv, trials.csv, tlx.csv,
    likert.csv, rankings.csv, ticks.csv (one row per logged tick), codebook.csv (every
    column of every file), study.json and README.txt. Real system names: the
    experimenter's view."""
    # pandas comes with the export: imported here, so that other commands do not pay for it.
    from study.export.bundle import AUDIT_ACTION, write_bundle

    settings = Settings()
    try:
        upgrade(settings.database_url)
        engine = make_engine(settings.database_url)
        try:
            with Session(engine) as session:
                bundle = write_bundle(session, study, out)
                record(
                    session,
                    actor=cli_actor(),
                    action=AUDIT_ACTION,
                    study_id=study,
                    after=bundle.audit_after("cli"),
                )
                session.commit()
        finally:
            engine.dispose()
    except StudyError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    rows = ", ".join(f"{name} {count}" for name, count in bundle.rows.items())
    typer.echo(f"study {study} exported to {out}: {rows} rows")
