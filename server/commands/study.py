"""`pointandgo study ...`: studies made from protocol presets (the experimenter's view:
real system names)."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Annotated, Any, TypeVar

import typer

from study.errors import StudyError
from study.presets import PRESET_NAMES

T = TypeVar("T")

app = typer.Typer(help="Studies: create one from a protocol preset.", no_args_is_help=True)


@app.command()
def create(
    preset: Annotated[str, typer.Option(help=f"Protocol preset: {', '.join(PRESET_NAMES)}.")],
    participants: Annotated[
        int | None,
        typer.Option(
            min=0,
            max=1000,
            help="Participants to enrol now [default: one of each Latin-square order of its systems].",
        ),
    ] = None,
    as_json: Annotated[
        bool,
        typer.Option(
            "--json", help='One JSON object: {"study", "participants": [{"code", "link", "order"}]}.'
        ),
    ] = False,
    name: Annotated[
        str | None, typer.Option(help="The study's name [default: the preset's title and the date].")
    ] = None,
    base_url: Annotated[
        str | None,
        typer.Option(
            help="Where participants reach this server [default: http://HOST:PORT of the settings]."
        ),
    ] = None,
) -> None:
    """Create a study from a preset, with its participants, in the database of the
    settings (migrated to the newest schema first); print each participant's code,
    link and system order."""
    from sqlmodel import Session

    from controllers import SYSTEM_NAMES
    from server.settings import Settings
    from study.counterbalance import williams_square
    from study.database import make_engine, upgrade
    from study.enrolment import create_study
    from study.presets import load_preset

    settings = Settings()
    loaded = _or_exit(lambda: load_preset(preset))
    usable = _or_exit(lambda: loaded.usable(SYSTEM_NAMES))
    count = len(williams_square(len(usable.systems))) if participants is None else participants
    _or_exit(lambda: upgrade(settings.database_url))
    engine = make_engine(settings.database_url)
    try:
        with Session(engine) as session:
            study, enrolled = _or_exit(
                lambda: create_study(session, usable, count, known_systems=SYSTEM_NAMES, name=name)
            )
            links = (base_url or f"http://{settings.host}:{settings.port}").rstrip("/")
            rows = [
                {"code": p.code, "link": f"{links}/p/{p.token}", "order": list(p.system_order)}
                for p in enrolled
            ]
            summary = f"study {study.id}: {study.name} (preset {study.preset} {study.preset_version})"
            study_id = study.id
    finally:
        engine.dispose()
    left_out = [system for system in loaded.system_names if system not in usable.system_names]
    if left_out:
        typer.echo(f"note: not implemented yet, so left out: {', '.join(left_out)}", err=True)
    if as_json:
        typer.echo(json.dumps({"study": study_id, "participants": rows}))
        return
    typer.echo(summary)
    for row in rows:
        typer.echo(f"{row['code']}  {row['link']}  {', '.join(row['order'])}")


@app.command(name="list")
def list_studies() -> None:
    """Print every study in the database of the settings: id, name, preset and version,
    and its participants by status."""
    from sqlmodel import Session, col, func, select

    from server.settings import Settings
    from study.database import make_engine, upgrade
    from study.tables import Participant, Study

    settings = Settings()
    _or_exit(lambda: upgrade(settings.database_url))
    engine = make_engine(settings.database_url)
    try:
        with Session(engine) as session:
            counts: dict[Any, dict[str, int]] = {}
            tally = select(Participant.study_id, Participant.status, func.count()).group_by(
                col(Participant.study_id), col(Participant.status)
            )
            for study_id, status, n in session.exec(tally):
                counts.setdefault(study_id, {})[status] = n
            for study in session.exec(select(Study).order_by(col(Study.id))):
                by_status = ", ".join(
                    f"{n} {status}" for status, n in sorted(counts.get(study.id, {}).items())
                )
                closed = "" if study.closed_at is None else ", closed"
                typer.echo(
                    f"{study.id}  {study.name}  ({study.preset} {study.preset_version}{closed}): "
                    f"{by_status or 'no participants'}"
                )
    finally:
        engine.dispose()


def _or_exit(action: Callable[[], T]) -> T:
    """The action's result; a preset or database that cannot be used ends the command
    with its reason in one line and exit code 2."""
    try:
        return action()
    except StudyError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
