"""`pointandgo admin ...`: experimenter accounts, on the database of the settings
(POINTANDGO_DATABASE_URL), migrated to the newest schema first. Every change is in the
audit log, as "cli:<user>"."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Annotated, TypeVar

import typer
from sqlmodel import Session

from server.settings import Settings
from study.accounts.audit import cli_actor
from study.accounts.experimenters import (
    check_name,
    create_experimenter,
    disable_experimenter,
    enable_experimenter,
    list_experimenters,
    set_password,
)
from study.accounts.passwords import MIN_PASSWORD_LENGTH, check_password
from study.errors import StudyError
from study.storage.database import make_engine, upgrade

T = TypeVar("T")

app = typer.Typer(
    help="Experimenter accounts: create, list, disable and enable them, set a new password.",
    no_args_is_help=True,
)

NameArgument = Annotated[
    str, typer.Argument(help="The login name: 1 to 64 letters, digits, '.', '_' or '-'.")
]


@app.command("create-user")
def create_user(
    name: NameArgument,
    password_stdin: Annotated[
        bool,
        typer.Option("--password-stdin", help="Read the password from the first line of standard input."),
    ] = False,
) -> None:
    """Make an experimenter account; the password is asked twice (or read from standard input)."""
    _or_exit(lambda: check_name(name))  # before asking for a secret
    password = _read_password(password_stdin)
    with _database() as session:
        made = _or_exit(lambda: create_experimenter(session, name, password, actor=cli_actor()))
    typer.echo(f"experimenter {made.name} created: log in at /admin/login")


@app.command("set-password")
def set_user_password(
    name: NameArgument,
    password_stdin: Annotated[
        bool,
        typer.Option("--password-stdin", help="Read the password from the first line of standard input."),
    ] = False,
) -> None:
    """Give an account a new password (asked twice, or read from standard input); its open logins end."""
    _or_exit(lambda: check_name(name))
    password = _read_password(password_stdin)
    with _database() as session:
        _or_exit(lambda: set_password(session, name, password, actor=cli_actor()))
    typer.echo(f"experimenter {name}: new password set; its open logins have ended")


@app.command("list-users")
def list_users() -> None:
    """Print every account: name, created, last login, and whether it is disabled."""
    with _database() as session:
        for account in list_experimenters(session):
            last = account.last_login_at.isoformat(timespec="seconds") if account.last_login_at else "never"
            state = "disabled" if account.disabled_at is not None else "enabled"
            created = account.created_at.isoformat(timespec="seconds")
            typer.echo(f"{account.name}\t{state}\tcreated {created}\tlast login {last}")


@app.command("disable-user")
def disable_user(name: NameArgument) -> None:
    """Disable an account: it cannot log in any more, and its open logins end now."""
    with _database() as session:
        _or_exit(lambda: disable_experimenter(session, name, actor=cli_actor()))
    typer.echo(f"experimenter {name} disabled")


@app.command("enable-user")
def enable_user(name: NameArgument) -> None:
    """Enable a disabled account again: it can log in with its password (its old logins stay ended)."""
    with _database() as session:
        _or_exit(lambda: enable_experimenter(session, name, actor=cli_actor()))
    typer.echo(f"experimenter {name} enabled: it can log in at /admin/login")


def _read_password(from_stdin: bool) -> str:
    if from_stdin:
        password = sys.stdin.readline().removesuffix("\n").removesuffix("\r")
    else:
        password = typer.prompt(
            f"Password (at least {MIN_PASSWORD_LENGTH} characters)", hide_input=True, confirmation_prompt=True
        )
    _or_exit(lambda: check_password(password))
    return password


@contextmanager
def _database() -> Iterator[Session]:
    settings = Settings()
    _or_exit(lambda: upgrade(settings.database_url))
    engine = make_engine(settings.database_url)
    try:
        with Session(engine) as session:
            yield session
    finally:
        engine.dispose()


def _or_exit(action: Callable[[], T]) -> T:
    try:
        return action()
    except StudyError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
