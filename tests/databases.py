"""Databases for tests: each test gets one of its own, on SQLite or on PostgreSQL.

A migrated database is a copy of one template migrated once per test session (a
file copy for SQLite, ``CREATE DATABASE ... TEMPLATE`` for PostgreSQL), so a test
that needs the schema pays for a copy, not for the migrations.

Each test process that makes PostgreSQL databases owns them: before its first one
it takes an advisory lock of its own on the server's ``test`` database, held by
one connection for as long as the process lives, and the lock's key is in the
name of every database it makes (``pointandgo_test_<key>_...``). PostgreSQL
releases the lock when that connection ends, however the process ends, so a run
that was killed (and left its template and the databases of the tests it was
running) is known by its free lock. The next process to take its own lock drops
the databases of every owner whose lock it can take, and none of an owner that
holds its lock: a concurrent run, an xdist worker beside it.
"""

from __future__ import annotations

import os
import queue
import re
import secrets
import shutil
import sqlite3
import threading
from pathlib import Path

import pytest
import sqlalchemy as sa

from study.storage.database import upgrade

BACKENDS = ("sqlite", "postgresql")

ON_SQLITE = pytest.mark.sqlite_only
"""``pytestmark`` of a web-layer module whose subject is what its pages say, whom its
guards let in and what it refuses in words: its tests run on SQLite only (their
PostgreSQL cases are deselected: tests/conftest.py). What its routes write and read is
the study package's (study/), whose tests run on both backends, as do the modules whose
subject is the storage itself (the study's records, the export, migrations, the
participant API's answers, logins' stored times, the fuzzers' stored answers, trials'
ownership and logs, replays' stored ticks, the export's writer)."""
ON_BOTH = pytest.mark.both_databases
"""A test of an ON_SQLITE module that runs on both backends all the same: one that goes
through its routes' own queries."""

POSTGRESQL_SERVER = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
"""The machine's PostgreSQL (trust authentication); its database ``test`` is only used
to create and drop each test's own database."""

POSTGRESQL_PROBE_TIMEOUT_S = 3
"""How long to wait for the PostgreSQL server before its tests skip [s]."""

NAME_PREFIX = "pointandgo_test_"
OWNER_LOCK_CLASS = 0x706E6774
"""The first key of the advisory locks that test processes hold on ``test`` (b"pngt"); the
second is the owner's key, in its databases' names. The two-integer form of the
lock keeps clear of the one-bigint key a migration takes (study/storage/database.py)."""
OWNER_KEYS = 2**31 - 1
"""Owner keys are drawn from 1 to this (a positive int4, as the lock takes it)."""
_OWNED_NAME = re.compile(rf"{NAME_PREFIX}([0-9a-f]{{8}})_")


def sqlite_url(path: Path) -> str:
    """The URL of a SQLite file (an absolute path gives the four slashes)."""
    return f"sqlite:///{path.resolve()}"


def postgresql_url(name: str) -> str:
    return sa.make_url(POSTGRESQL_SERVER).set(database=name).render_as_string(hide_password=False)


def unique_name(kind: str = "") -> str:
    """A name for a new PostgreSQL database of this process's own, which no other test
    (nor a concurrent test run) uses; the first call takes this process's owner lock,
    and first drops what killed runs left (drop_abandoned)."""
    return f"{NAME_PREFIX}{_owner_key():08x}_{kind}{secrets.token_hex(6)}"


def owner_of(name: str) -> int | None:
    """The owner key in a test database's name (None: not a name unique_name made)."""
    match = _OWNED_NAME.match(name)
    return int(match.group(1), 16) if match else None


def existing_names() -> list[str]:
    """The names of the server's databases that tests made (unique_name's prefix)."""
    with _server().connect() as connection:
        query = sa.text("SELECT datname FROM pg_database WHERE starts_with(datname, :prefix)")
        return list(connection.execute(query, {"prefix": NAME_PREFIX}).scalars())


def drop_abandoned() -> list[str]:
    """Drop the test databases whose owner process has ended (PostgreSQL has released
    its lock); the names dropped. A database of a live owner, or without an owner in
    its name, is left alone."""
    owned: dict[int, list[str]] = {}
    for name in existing_names():
        if (key := owner_of(name)) is not None:
            owned.setdefault(key, []).append(name)
    dropped: list[str] = []
    with _server().connect() as connection:
        for key, names in owned.items():
            if not _try_owner_lock(connection, key):
                continue  # its owner runs
            for name in names:  # held, the key cannot be drawn by a new owner meanwhile
                connection.exec_driver_sql(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
                dropped.append(name)
            connection.execute(sa.text("SELECT pg_advisory_unlock(:class, :key)"), _lock_key(key))
    return dropped


_owner: list[tuple[sa.Connection, int]] = []
"""This process's lock connection and owner key, once taken (kept: closing the
connection, or letting it be collected, would release the lock)."""


def _owner_key() -> int:
    if not _owner:
        require_postgresql()
        connection = _server().connect()
        while not _try_owner_lock(connection, key := 1 + secrets.randbelow(OWNER_KEYS)):
            pass  # a live owner has drawn it
        _owner.append((connection, key))
        drop_abandoned()
    return _owner[0][1]


def _try_owner_lock(connection: sa.Connection, key: int) -> bool:
    taken = connection.execute(sa.text("SELECT pg_try_advisory_lock(:class, :key)"), _lock_key(key))
    return bool(taken.scalar())


def _lock_key(key: int) -> dict[str, int]:
    return {"class": OWNER_LOCK_CLASS, "key": key}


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


DROP_THREADS = 4
"""Drops at once. Each DROP DATABASE waits for a checkpoint it forces, which on a loaded
machine took up to 19 s (PostgreSQL's log: the dirty pages of the databases the tests had
made since), and the drops queued behind it; drops that wait together share the next
checkpoint."""


class _LaterDrops:
    """Test databases dropped by threads of their own while the next tests run: a drop
    takes PostgreSQL 0.1-0.2 s on a quiet machine, and the 500-odd PostgreSQL tests each
    waited for theirs. What a killed process left undropped, the next one's owner sweep
    drops."""

    def __init__(self) -> None:
        self._names: queue.Queue[str] = queue.Queue()
        self._threads: list[threading.Thread] = []
        self.failed: list[str] = []
        """What could not be dropped, and why (left for the next run's sweep)."""

    def add(self, name: str) -> None:
        if not self._threads:
            self._threads = [
                threading.Thread(target=self._run, name=f"drop-test-databases-{number}", daemon=True)
                for number in range(DROP_THREADS)
            ]
            for thread in self._threads:
                thread.start()
        self._names.put(name)

    def wait(self) -> None:
        """Until every database handed over is dropped."""
        self._names.join()

    def _run(self) -> None:
        while True:
            name = self._names.get()
            try:
                drop_postgresql_database(name)
            except sa.exc.SQLAlchemyError as error:  # the sweep of the next run drops it
                self.failed.append(f"{name}: {error}")
            finally:
                self._names.task_done()


_later = _LaterDrops()


def drop_postgresql_database_later(name: str) -> None:
    """Drop a test's database soon, on another thread (wait_for_drops waits for all)."""
    _later.add(name)


def wait_for_drops() -> None:
    """Until every database handed to drop_postgresql_database_later is dropped."""
    _later.wait()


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
