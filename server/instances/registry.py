"""This instance's registration in the study database, its heartbeat, and which
instances are alive.

An instance holds its name while it runs: on PostgreSQL an advisory lock on the name
(held by one connection for the instance's life: the database server releases it when
the process ends, however it ends, so an instance restarted after a kill takes its name
back at once), on SQLite a lock on a file beside the database, for the whole database
(SQLite is one host's, with one writer: several instances need PostgreSQL). Its row in
``instance`` says when it last beat; one older than the expiry is gone, and another
instance interrupts its running trials (server/trials/runner.py).

Times are the database's (PostgreSQL's ``now()``): instances on several hosts need not
agree on the time. An instance judges others gone only once it has itself beaten without
a miss for a whole expiry (:meth:`InstanceRegistry.judges`): after the database was away,
every heartbeat is old, its own included, and none is gone for that.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import secrets
import time
import zlib
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import sqlalchemy as sa
from sqlmodel import Session, col, select

from server.instances.signing import key_check
from study.storage.database import DatabaseError
from study.storage.tables import Instance, utc_now

log = logging.getLogger(__name__)

NAME_LOCK_CLASS = 0x706E6769
"""The first key of an instance's advisory lock on its name (b"pngi"); the second is the
name's CRC-32 as a signed int4. A collision of two names' CRCs refuses the second to
start, as a taken name would: rename one."""
SQLITE_IN_USE = (
    "another pointandgo server runs on this SQLite study database; one server runs a SQLite"
    " database's trials (stop the other, give this one its own POINTANDGO_DATABASE_URL, or put"
    " several instances on PostgreSQL)"
)


def name_taken(name: str) -> str:
    return (
        f"an instance named {name!r} runs on this study database already: give this one another"
        " POINTANDGO_INSTANCE, or stop the other"
    )


def another_key(name: str) -> str:
    return (
        f"instance {name!r} serves this study database with another secret key: every instance"
        " of a database needs the same POINTANDGO_SECRET_KEY"
    )


class InstanceRegistry:
    """This instance (``name``, signing with ``key``) in the database ``engine``:
    :meth:`register` at start, :meth:`beat` every heartbeat, :meth:`close` at the end."""

    def __init__(self, engine: sa.Engine, name: str, key: bytes, *, expiry_s: float) -> None:
        self.engine = engine
        self.name = name
        self.key = key
        self.expiry = timedelta(seconds=expiry_s)
        self.run = secrets.token_hex(8)
        self._check = key_check(key)
        self._held = contextlib.ExitStack()
        self._beating_since: float | None = None
        """Since when every heartbeat was written (time.monotonic() [s]; None: the last failed)."""

    def register(self) -> None:
        """Take the name and write this instance's row; DatabaseError if the name is taken,
        or a live instance signs with another key."""
        self._held.enter_context(self._hold_name())
        try:
            with Session(self.engine) as db, db.begin():
                now = self._now(db)
                for other in db.exec(select(Instance).where(col(Instance.name) != self.name)):
                    if self._fresh(other, now) and other.key_check != self._check:
                        raise DatabaseError(another_key(other.name))
                self._write(db, now)
        except BaseException:
            self._held.close()
            raise
        self._beating_since = time.monotonic()
        log.info("instance %s registered (run %s)", self.name, self.run)

    def beat(self) -> None:
        """Write the heartbeat. A row that is gone (an instance deemed gone while it stalled
        had its row deleted) is written again; one that another run of this name wrote (the
        name taken while this one's lock was lost with a database restart) is DatabaseError."""
        try:
            with Session(self.engine) as db, db.begin():
                now = self._now(db)
                updated: sa.CursorResult[Any] = db.execute(  # type: ignore[assignment]
                    sa.update(Instance)
                    .where(col(Instance.name) == self.name, col(Instance.run) == self.run)
                    .values(heartbeat_at=now)
                )
                if updated.rowcount == 0:
                    other = db.get(Instance, self.name)
                    if other is not None and self._fresh(other, now):
                        raise DatabaseError(name_taken(self.name))
                    log.warning("instance %s: its registration had lapsed; written again", self.name)
                    self._write(db, now)
        except BaseException:
            self._beating_since = None
            raise
        if self._beating_since is None:
            self._beating_since = time.monotonic()

    def judges(self) -> bool:
        """Whether this instance may judge others gone: it has beaten without a miss for a
        whole expiry, so that a heartbeat older than that is the other's silence, not the
        database's."""
        since = self._beating_since
        return since is not None and time.monotonic() - since >= self.expiry.total_seconds()

    def alive(self, db: Session) -> set[str]:
        """The names of the instances whose heartbeat has not expired (this one's included)."""
        cutoff = self._now(db) - self.expiry
        names = db.exec(select(Instance.name).where(col(Instance.heartbeat_at) >= cutoff))
        return {*names, self.name}

    def is_alive(self, db: Session, name: str) -> bool:
        if name == self.name:
            return True
        row = db.get(Instance, name)
        return row is not None and self._fresh(row, self._now(db))

    def forget_gone(self, db: Session) -> None:
        """Delete the rows of instances whose heartbeat has expired (their trials interrupted first)."""
        cutoff = self._now(db) - self.expiry
        db.execute(
            sa.delete(Instance).where(col(Instance.heartbeat_at) < cutoff, col(Instance.name) != self.name)
        )

    def close(self) -> None:
        """Delete this instance's row (it is gone at once, not after the expiry) and free its name."""
        try:
            with Session(self.engine) as db, db.begin():
                db.execute(
                    sa.delete(Instance).where(col(Instance.name) == self.name, col(Instance.run) == self.run)
                )
        except (sa.exc.OperationalError, sa.exc.InterfaceError) as error:  # the database away: it expires
            log.warning("instance %s: its registration could not be deleted (%s)", self.name, error)
        finally:
            self._held.close()

    @staticmethod
    def _now(db: Session) -> datetime:
        """The database's time (PostgreSQL's, at its transaction's start), or this host's on
        SQLite (a database of one host)."""
        if db.get_bind().dialect.name == "postgresql":
            moment: datetime = db.execute(sa.select(sa.func.now())).scalar_one()
            return moment.astimezone(UTC)
        return utc_now()

    def _fresh(self, row: Instance, now: datetime) -> bool:
        return row.heartbeat_at >= now - self.expiry

    def _write(self, db: Session, now: datetime) -> None:
        row = db.get(Instance, self.name)
        if row is None:
            row = Instance(
                name=self.name, run=self.run, key_check=self._check, started_at=now, heartbeat_at=now
            )
        else:
            row.run, row.key_check, row.started_at, row.heartbeat_at = self.run, self._check, now, now
        db.add(row)

    @contextlib.contextmanager
    def _hold_name(self) -> Iterator[None]:
        if self.engine.dialect.name == "sqlite":
            with _file_lock(Path(str(self.engine.url.database) + ".server-lock")):
                yield
            return
        key = zlib.crc32(self.name.encode()) - (1 << 31)  # a signed int4
        with self.engine.connect() as connection:
            taken = connection.execute(
                sa.text("SELECT pg_try_advisory_lock(:class, :key)"), {"class": NAME_LOCK_CLASS, "key": key}
            )
            if not taken.scalar():
                raise DatabaseError(name_taken(self.name))
            connection.commit()
            try:
                yield
            finally:  # a connection cut (the database restarted) took its lock with it
                with contextlib.suppress(sa.exc.OperationalError, sa.exc.InterfaceError):
                    connection.execute(
                        sa.text("SELECT pg_advisory_unlock(:class, :key)"),
                        {"class": NAME_LOCK_CLASS, "key": key},
                    )


@contextlib.contextmanager
def _file_lock(path: Path) -> Iterator[None]:
    with path.open("a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise DatabaseError(SQLITE_IN_USE) from None
        yield  # closing the file releases the lock
