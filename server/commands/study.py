"""`pointandgo study ...`: studies made from protocol presets, and their participants
(the experimenter's view: real system names). Every command works on the database
of the settings (POINTANDGO_DATABASE_URL), migrated to the newest schema first.
Every change is audited as "cli:<user>" (the operating system's user name), in the
same transaction as the change."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Annotated, Any, Literal, TypeVar

import typer
from sqlmodel import Session, col, func, select

from controllers import SYSTEM_NAMES
from server.protocols import runnable, study_runnable
from server.settings import Settings
from study.accounts.audit import cli_actor
from study.errors import StudyError
from study.participants.closing import close_study
from study.participants.data_deletion import delete_data
from study.participants.enrolment import (
    MAX_PARTICIPANTS,
    create_study,
    enrol_many,
    participant_by_code,
    release_slot,
    study_by_id,
)
from study.participants.invalidation import invalidate_trial
from study.protocol.counterbalance import williams_square
from study.protocol.presets import PRESET_NAMES, load_preset
from study.storage.database import make_engine, upgrade
from study.storage.tables import Participant, Study

T = TypeVar("T")

app = typer.Typer(
    help="Studies: create one from a protocol preset, enrol and withdraw participants.", no_args_is_help=True
)

JsonOption = Annotated[
    bool,
    typer.Option("--json", help='One JSON object: {"study", "participants": [{"code", "link", "order"}]}.'),
]
BaseUrlOption = Annotated[
    str | None,
    typer.Option(help="Where participants reach this server (default: http://HOST:PORT of the settings)."),
]
StudyOption = Annotated[int, typer.Option("--study", help="The study's id (see pointandgo study list).")]
CodeOption = Annotated[str, typer.Option("--code", help='The participant\'s code, e.g. "P02".')]


@app.command()
def create(
    preset: Annotated[str, typer.Option(help=f"Protocol preset: {', '.join(PRESET_NAMES)}.")],
    participants: Annotated[
        int | None,
        typer.Option(
            min=0,
            max=MAX_PARTICIPANTS,
            help="Participants to enrol now (default: one of each Latin-square order of its systems).",
        ),
    ] = None,
    as_json: JsonOption = False,
    name: Annotated[
        str | None, typer.Option(help="The study's name (default: the preset's title and the date).")
    ] = None,
    base_url: BaseUrlOption = None,
    contact: Annotated[
        str | None,
        typer.Option(
            help="Whom participants write to, as the consent page says it (without it the links open only "
            "once it is set on the study's admin page)."
        ),
    ] = None,
) -> None:
    """Create a study from a preset, with its participants; print each participant's
    code, link and system order."""
    loaded = _or_exit(lambda: load_preset(preset))
    usable = _or_exit(lambda: runnable(loaded))
    count = len(williams_square(len(usable.systems))) if participants is None else participants
    with _database() as (session, links):
        study, enrolled = _or_exit(
            lambda: create_study(
                session,
                usable,
                count,
                known_systems=SYSTEM_NAMES,
                name=name,
                actor=cli_actor(),
                contact=contact,
            )
        )
        summary = f"study {study.id}: {study.name} (preset {study.preset} {study.preset_version})"
        if study.contact is None:
            summary += "; its links open once the consent page's contact is set (the study's admin page)"
        _print(study.id, summary, enrolled, base_url or links, as_json)


@app.command()
def enrol(
    study: StudyOption,
    participants: Annotated[int, typer.Option(min=1, max=MAX_PARTICIPANTS, help="How many to enrol.")] = 1,
    as_json: JsonOption = False,
    base_url: BaseUrlOption = None,
) -> None:
    """Enrol more participants into a study (freed slots of withdrawn or excluded
    participants first); print their codes, links and system orders."""
    with _database() as (session, links):
        found = _or_exit(lambda: study_by_id(session, study))
        _or_exit(lambda: study_runnable(found))  # its files may be gone since it was made
        enrolled = _or_exit(lambda: enrol_many(session, found, participants, actor=cli_actor()))
        _print(found.id, f"study {found.id}: {found.name}", enrolled, base_url or links, as_json)


@app.command()
def withdraw(study: StudyOption, code: CodeOption) -> None:
    """Mark a participant withdrawn: their link changes nothing any more, what they
    did stays stored, and their slot goes to the next participant enrolled."""
    _leave(study, code, "withdrawn")


@app.command()
def exclude(study: StudyOption, code: CodeOption) -> None:
    """Mark a participant excluded (as withdraw, by the experimenter's decision)."""
    _leave(study, code, "excluded")


@app.command()
def close(study: StudyOption) -> None:
    """Close a study: it enrols nobody any more and its participants' links say it is
    closed. A trial the database still has running ends as abandoned (stop the server
    first, or close from the admin pages, which also stops its live session)."""
    with _database() as (session, _):
        found = _or_exit(lambda: study_by_id(session, study))
        _or_exit(lambda: close_study(session, found, actor=cli_actor()))
        typer.echo(f"study {found.id}: {found.name} is closed")


@app.command(name="delete-data")
def delete_data_command(
    study: StudyOption,
    code: CodeOption,
    reason: Annotated[str | None, typer.Option(help="Why, for the audit log.")] = None,
) -> None:
    """Delete a participant's data at their request (trials with their logs, answers,
    rankings, notes, answers about themselves); they stay as withdrawn. Refused while
    a trial of theirs runs (stop it from the admin pages, or stop the server)."""
    with _database() as (session, _):
        found = _or_exit(lambda: study_by_id(session, study))
        participant = _or_exit(lambda: participant_by_code(session, found, code))
        counts = _or_exit(lambda: delete_data(session, participant, actor=cli_actor(), reason=reason))
        said = ", ".join(f"{n} {name.replace('_', ' ')}" for name, n in counts.items())
        typer.echo(f"{participant.code} of study {found.id}: data deleted ({said})")


@app.command()
def invalidate(
    trial: Annotated[int, typer.Option("--trial", help="The trial's id (the admin pages show it).")],
    reason: Annotated[str, typer.Option(help="Why the trial does not count (required).")],
) -> None:
    """Mark a finished practice or recorded trial invalid; its step runs again as the
    participant's next step, as a new attempt with a new seed."""
    with _database() as (session, _):
        marked = _or_exit(lambda: invalidate_trial(session, trial, reason, actor=cli_actor()))
        typer.echo(f"trial {marked.id} ({marked.step_key}) is invalid; its step runs again next")


@app.command()
def participants(study: StudyOption, as_json: JsonOption = False, base_url: BaseUrlOption = None) -> None:
    """Print every participant of a study with their code, link, system order and
    status (a link lost since the study was made can be handed out again)."""
    with _database() as (session, links):
        found = _or_exit(lambda: study_by_id(session, study))
        everyone = session.exec(
            select(Participant).where(col(Participant.study_id) == found.id).order_by(col(Participant.id))
        ).all()
        summary = f"study {found.id}: {found.name}"
        _print(found.id, summary, everyone, base_url or links, as_json, with_status=True)


@app.command(name="list")
def list_studies() -> None:
    """Print every study: id, name, preset and version, and its participants by status."""
    with _database() as (session, _):
        counts: dict[Any, dict[str, int]] = {}
        tally = select(Participant.study_id, Participant.status, func.count()).group_by(
            col(Participant.study_id), col(Participant.status)
        )
        for study_id, status, n in session.exec(tally):
            counts.setdefault(study_id, {})[status] = n
        for study in session.exec(select(Study).order_by(col(Study.id))):
            by_status = ", ".join(f"{n} {status}" for status, n in sorted(counts.get(study.id, {}).items()))
            closed = "" if study.closed_at is None else ", closed"
            typer.echo(
                f"{study.id}  {study.name}  ({study.preset} {study.preset_version}{closed}): "
                f"{by_status or 'no participants'}"
            )


def _leave(study: int, code: str, status: Literal["withdrawn", "excluded"]) -> None:
    with _database() as (session, _):
        found = _or_exit(lambda: study_by_id(session, study))
        participant = _or_exit(lambda: participant_by_code(session, found, code))
        _or_exit(lambda: release_slot(session, participant, status, actor=cli_actor()))
        typer.echo(f"{participant.code} of study {found.id} is {status}: slot {participant.slot} is free")


@contextmanager
def _database() -> Iterator[tuple[Session, str]]:
    """A session on the settings' database (upgraded first) and the default base of links."""
    settings = Settings()
    _or_exit(lambda: upgrade(settings.database_url))
    engine = make_engine(settings.database_url)
    try:
        with Session(engine) as session:
            yield session, f"http://{settings.host}:{settings.port}"
    finally:
        engine.dispose()


def _print(
    study_id: int | None,
    summary: str,
    enrolled: Sequence[Participant],
    base_url: str,
    as_json: bool,
    *,
    with_status: bool = False,
) -> None:
    links = base_url.rstrip("/")
    rows: list[dict[str, Any]] = [
        {"code": p.code, "link": f"{links}/p/{p.token}", "order": list(p.system_order)}
        | ({"status": p.status} if with_status else {})
        for p in enrolled
    ]
    if as_json:
        typer.echo(json.dumps({"study": study_id, "participants": rows}))
        return
    typer.echo(summary)
    for row in rows:
        status = f"  {row['status']}" if with_status else ""
        typer.echo(f"{row['code']}  {row['link']}  {', '.join(row['order'])}{status}")


def _or_exit(action: Callable[[], T]) -> T:
    """The action's result; a preset, study or database that cannot be used ends the
    command with its reason in one line and exit code 2."""
    try:
        return action()
    except StudyError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
