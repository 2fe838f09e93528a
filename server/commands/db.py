"""`pointandgo db ...`: the study database's schema."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated, TypeVar

import typer

from study.storage.database import DatabaseError

T = TypeVar("T")

app = typer.Typer(help="The study database: bring its schema up to date.", no_args_is_help=True)

UrlOption = Annotated[
    str | None,
    typer.Option(
        "--url",
        help="SQLAlchemy URL, e.g. sqlite:///data/pointandgo.db or postgresql://user@host/name"
        " (default: POINTANDGO_DATABASE_URL, else settings).",
    ),
]


@app.command()
def upgrade(url: UrlOption = None) -> None:
    """Migrate the database to the newest schema (a new SQLite file is created) and
    print the revision it reached."""
    from study.storage.database import head_revision
    from study.storage.database import upgrade as upgrade_to

    reached = _or_exit(lambda: upgrade_to(_url(url)))
    typer.echo(_described(reached, head_revision()))


@app.command()
def current(url: UrlOption = None) -> None:
    """Print the revision the database is at, and whether it is the newest."""
    from study.storage.database import current_revision, head_revision

    typer.echo(_described(_or_exit(lambda: current_revision(_url(url))), head_revision()))


@app.command()
def revision(
    message: Annotated[str, typer.Option("--message", "-m", help="What the migration changes, in words.")],
    empty: Annotated[
        bool, typer.Option("--empty", help="Write empty upgrade and downgrade (no comparison).")
    ] = False,
    url: UrlOption = None,
) -> None:
    """Write the next migration into migrations/versions (of a source checkout): the
    operations that turn the schema of the database (at the newest revision) into the
    one study/storage/tables.py declares. Review it before use (docs/database.md)."""
    from study.storage.database import new_revision

    written: Path = _or_exit(lambda: new_revision(_url(url), message, autogenerate=not empty))
    typer.echo(str(written))


def _url(given: str | None) -> str:
    if given is not None:
        return given
    from server.settings import Settings

    return Settings().database_url


def _described(revision: str | None, head: str) -> str:
    if revision is None:
        return f"none (an empty database; the newest revision is {head})"
    return f"{revision} (head)" if revision == head else f"{revision} (the newest revision is {head})"


def _or_exit(action: Callable[[], T]) -> T:
    """The action's result; a database that cannot be used ends the command with its
    reason in one line and exit code 2."""
    try:
        return action()
    except DatabaseError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
