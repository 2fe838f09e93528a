"""The study database: engines for SQLite and PostgreSQL, and its schema's migrations.

A URL is a SQLAlchemy URL: ``sqlite:///data/pointandgo.db`` (a file, relative to the
working folder; four slashes for an absolute path) or
``postgresql://user@host:5432/name`` (through psycopg 3). Alembic's migrations in the
``migrations`` package are the only way the schema changes; its configuration is built
here, so no ``alembic.ini`` is needed.
"""

from __future__ import annotations

from argparse import Namespace
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import sqlalchemy as sa
from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from alembic.util import CommandError

import migrations
from study.errors import StudyError

MIGRATIONS_DIR = Path(migrations.__file__).parent
"""The Alembic script folder: env.py, script.py.mako and versions/."""

SQLITE_BUSY_TIMEOUT_MS = 5000
"""How long a SQLite connection waits for another's write lock before it fails [ms]:
writes here take milliseconds (a tick batch, an answer), so 5 s means a stuck writer."""

POSTGRESQL_CONNECT_TIMEOUT_S = 10
"""How long to wait for a PostgreSQL server to answer before saying it is unreachable [s]."""

VALID_URLS = "sqlite:///path/to/file.db or postgresql://user@host:5432/name"


class DatabaseError(StudyError):
    """A database that cannot be used: a bad URL, an unreachable server, a failed migration."""


def database_url(url: str) -> sa.URL:
    """The SQLAlchemy URL for ``url``: PostgreSQL through psycopg 3, SQLite through the
    standard library. Raises :class:`DatabaseError` for anything else."""
    try:
        parsed = sa.make_url(url)
    except sa.exc.ArgumentError:
        raise DatabaseError(f"not a database URL: {url!r}; valid: {VALID_URLS}") from None
    backend, _, driver = parsed.drivername.partition("+")
    if backend in ("postgresql", "postgres") and driver in ("", "psycopg"):
        return parsed.set(drivername="postgresql+psycopg")
    if backend == "sqlite" and driver in ("", "pysqlite"):
        if parsed.database in (None, "", ":memory:"):
            raise DatabaseError(
                f"an in-memory SQLite database keeps nothing: give a file, e.g. sqlite:///data/pointandgo.db"
                f" (got {url!r})"
            )
        return parsed
    raise DatabaseError(
        f"unsupported database {parsed.drivername!r} in {_shown(parsed)}; valid: {VALID_URLS}"
        " (PostgreSQL through psycopg 3)"
    )


MIGRATION_LOCK_KEY = 0x706F696E74616E64
"""PostgreSQL's advisory lock of a migration (b"pointand", a bigint), held until its
transaction ends: several instances that start together migrate one after the other,
and the later ones find the schema at head (SQLite takes its write lock: BEGIN IMMEDIATE)."""


def make_engine(url: str) -> sa.Engine:
    """An engine for the study database at ``url``.

    SQLite: the file's folder is created; every connection uses the write-ahead log
    (readers never wait for the writer), enforces foreign keys and waits up to
    :data:`SQLITE_BUSY_TIMEOUT_MS` for the write lock. PostgreSQL: psycopg 3, with
    connections checked before use (a restarted server is reconnected to).
    """
    parsed = database_url(url)
    if parsed.get_backend_name() == "postgresql":
        given = "connect_timeout" in parsed.query
        timeout = {} if given else {"connect_timeout": POSTGRESQL_CONNECT_TIMEOUT_S}
        return sa.create_engine(parsed, pool_pre_ping=True, connect_args=timeout)
    assert parsed.database is not None
    folder = Path(parsed.database).parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise DatabaseError(f"cannot create the folder {folder} for {_shown(parsed)}: {reason}") from None
    # A pooled connection is used by one thread at a time; requests and the recorder
    # thread take connections from the pool, so sqlite3's same-thread check is off.
    engine = sa.create_engine(parsed, connect_args={"check_same_thread": False})
    sa.event.listen(engine, "connect", _sqlite_pragmas)
    return engine


def _sqlite_pragmas(dbapi_connection: Any, _record: object) -> None:
    cursor = dbapi_connection.cursor()
    try:
        cursor.execute(f"PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS}")
        (mode,) = cursor.execute("PRAGMA journal_mode = WAL").fetchone()
        if mode != "wal":
            raise DatabaseError(
                f"SQLite refused the write-ahead log (journal mode {mode!r}); valid: a file on a local disk"
            )
        cursor.execute("PRAGMA foreign_keys = ON")
    finally:
        cursor.close()


def alembic_config() -> Config:
    """Alembic's configuration for the ``migrations`` package, built in code: new
    migration files are named ``<revision>_<slug of the message>.py``. Alembic's own
    messages ("Generating ...") are dropped: callers say what happened."""
    config = Config(cmd_opts=Namespace(quiet=True))
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    config.set_main_option("file_template", "%%(rev)s_%%(slug)s")
    return config


def head_revision() -> str:
    """The revision the newest migration brings a database to."""
    head = ScriptDirectory.from_config(alembic_config()).get_current_head()
    assert head is not None, "migrations/versions holds no migration"
    return head


def current_revision(url: str) -> str | None:
    """The revision the database at ``url`` is at; None for a database never migrated
    (a SQLite file that does not exist is not created)."""
    parsed = database_url(url)
    if parsed.get_backend_name() == "sqlite" and not Path(str(parsed.database)).exists():
        return None
    engine = make_engine(url)
    try:
        with _connected(engine) as connection:
            return MigrationContext.configure(connection).get_current_revision()
    finally:
        engine.dispose()


def upgrade(url: str, revision: str = "head") -> str | None:
    """Migrate the database at ``url`` up to ``revision``, in one transaction on both
    databases (a failed migration changes nothing); returns the revision reached."""
    _migrate(url, lambda config: command.upgrade(config, revision))
    return current_revision(url)


def downgrade(url: str, revision: str) -> str | None:
    """Migrate the database at ``url`` down to ``revision`` ("base": no table left, every
    row deleted); returns the revision reached (None at base)."""
    _migrate(url, lambda config: command.downgrade(config, revision))
    return current_revision(url)


def new_revision(url: str, message: str, *, autogenerate: bool = True) -> Path:
    """Write the next migration file (revision number head + 1) and return its path.

    With ``autogenerate``, its operations are what turns the schema of the database at
    ``url`` (which must be at head) into the one study.storage.tables declares: review them
    before use. Without, its upgrade and downgrade are empty, to be written by hand.
    """
    at = current_revision(url)
    if autogenerate and at != head_revision():
        raise DatabaseError(
            f"{_shown(database_url(url))} is at revision {at}, not at head {head_revision()}:"
            " run pointandgo db upgrade first"
        )
    number = f"{int(head_revision()) + 1:04d}"
    scripts: list[Any] = []

    def write(config: Config) -> None:
        made = command.revision(config, message=message, autogenerate=autogenerate, rev_id=number)
        scripts.extend(made if isinstance(made, list) else [made])

    _migrate(url, write)
    return Path(scripts[0].path)


def _migrate(url: str, action: Callable[[Config], None]) -> None:
    engine = _migration_engine(url)
    try:
        with _connected(engine) as connection, connection.begin():
            if connection.dialect.name == "postgresql":  # instances starting together migrate once
                connection.execute(sa.text("SELECT pg_advisory_xact_lock(:key)"), {"key": MIGRATION_LOCK_KEY})
            config = alembic_config()
            config.attributes["connection"] = connection
            try:
                action(config)
            except CommandError as error:
                raise DatabaseError(f"cannot migrate {_shown(engine.url)}: {error}") from None
            except sa.exc.DBAPIError as error:
                raise DatabaseError(
                    f"the database {_shown(engine.url)} refused the migration (nothing was changed):"
                    f" {_first_line(error)}"
                ) from None
            if connection.dialect.name == "sqlite":
                _check_foreign_keys(connection)
    finally:
        engine.dispose()


def _migration_engine(url: str) -> sa.Engine:
    """An engine whose SQLite transactions cover DDL too (the sqlite3 module leaves DDL
    outside any transaction), with foreign keys off while tables are rebuilt, as
    SQLite's own procedure for schema changes says; they are checked before commit."""
    engine = make_engine(url)
    if engine.dialect.name == "sqlite":
        sa.event.listen(engine, "connect", _sqlite_migration_connection)
        sa.event.listen(engine, "begin", lambda connection: connection.exec_driver_sql("BEGIN IMMEDIATE"))
    return engine


def _sqlite_migration_connection(dbapi_connection: Any, _record: object) -> None:
    dbapi_connection.isolation_level = None
    dbapi_connection.execute("PRAGMA foreign_keys = OFF")


def _check_foreign_keys(connection: sa.Connection) -> None:
    broken = connection.exec_driver_sql("PRAGMA foreign_key_check").fetchall()
    if broken:
        tables = sorted({row[0] for row in broken})
        raise DatabaseError(
            f"the migration left {len(broken)} rows whose foreign keys point nowhere"
            f" (tables {', '.join(tables)}); nothing was changed"
        )


@contextmanager
def _connected(engine: sa.Engine) -> Iterator[sa.Connection]:
    try:
        connection = engine.connect()
    except sa.exc.DBAPIError as error:
        raise DatabaseError(f"cannot open the database {_shown(engine.url)}: {_first_line(error)}") from None
    with connection:
        yield connection


def _first_line(error: sa.exc.DBAPIError) -> str:
    """The driver's own message, without SQLAlchemy's statement and background link."""
    lines = str(error.orig).strip().splitlines()
    return lines[0] if lines else type(error.orig).__name__


def _shown(url: sa.URL) -> str:
    return url.render_as_string(hide_password=True)
