"""Databases for tests: each test gets one of its own, on SQLite or on PostgreSQL.

A migrated database is a copy of one template migrated once per test session (a
file copy for SQLite, ``CREATE DATABASE ... TEMPLATE`` for PostgreSQL), so a test
that needs the schema pays for a copy, not for the migrations.
"""

from __future__ import annotations

import os
import secrets
import shutil
import sqlite3
from pathlib import Path

import pytest
import sqlalchemy as sa

from study.storage.database import upgrade

BACKENDS = ("sqlite", "postgresql")

POSTGRESQL_SERVER = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
"""The machine's PostgreSQL (trust authentication); its database ``test`` is only used
to create and drop each test's own database."""

POSTGRESQL_PROBE_TIMEOUT_S = 3
"""How long to wait for the PostgreSQL server before its tests skip [s]."""

NAME_PREFIX = "pointandgo_test_"


def sqlite_url(path: Path) -> str:
    """The URL of a SQLite file (an absolute path gives the four slashes)."""
    return f"sqlite:///{path.resolve()}"


def postgresql_url(name: str) -> str:
    return sa.make_url(POSTGRESQL_SERVER).set(database=name).render_as_string(hide_password=False)


def unique_name(kind: str = "") -> str:
    """A database name no other test (nor a concurrent test run) uses."""
    return f"{NAME_PREFIX}{kind}{secrets.token_hex(6)}"


def require_postgresql() -> None:
    """Skip the test, saying why, when the PostgreSQL server does not answer; under CI
    (CI=true) fail instead: there the database tests must run."""
    reason = _postgresql_unavailable()
    if reason is None:
        return
    message = f"PostgreSQL at {POSTGRESQL_SERVER} is unreachable ({reason})"
    if os.environ.get("CI") == "true":
        pytest.fail(f"{message}; CI runs every database test on PostgreSQL", pytrace=False)
    pytest.skip(f"{message}: the PostgreSQL half of the database tests did not run")


_probed: list[str | None] = []


def _postgresql_unavailable() -> str | None:
    if not _probed:
        try:
            with _server().connect():
                _probed.append(None)
        except sa.exc.OperationalError as error:
            _probed.append(str(error.orig).strip().splitlines()[0])
    return _probed[0]


def _server() -> sa.Engine:
    return sa.create_engine(
        POSTGRESQL_SERVER,
        isolation_level="AUTOCOMMIT",
        poolclass=sa.pool.NullPool,
        connect_args={"connect_timeout": POSTGRESQL_PROBE_TIMEOUT_S},
    )


def create_postgresql_database(name: str, template: str | None = None) -> str:
    """Create an empty database, or a copy of ``template``; returns its URL."""
    copy = f' TEMPLATE "{template}"' if template is not None else ""
    with _server().connect() as connection:
        connection.exec_driver_sql(f'CREATE DATABASE "{name}"{copy}')
    return postgresql_url(name)


def drop_postgresql_database(name: str) -> None:
    """Drop a test's database, ending the connections still open to it."""
    with _server().connect() as connection:
        connection.exec_driver_sql(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def migrated_sqlite_template(path: Path) -> Path:
    """A SQLite file at head, whole in its main file (write-ahead log checkpointed), so
    that a file copy is a complete database."""
    upgrade(sqlite_url(path))
    connection = sqlite3.connect(path)
    try:
        connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    finally:
        connection.close()
    return path


def copy_sqlite(template: Path, path: Path) -> str:
    shutil.copyfile(template, path)
    return sqlite_url(path)


def migrated_postgresql_template() -> str:
    """A PostgreSQL database at head, no connection left open (a template must have none)."""
    name = unique_name("template_")
    upgrade(create_postgresql_database(name))
    return name
