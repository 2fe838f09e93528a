"""One server per study database: a lock held for the server's life.

At start a server interrupts every trial its database says is running (they were
left by a server that stopped); a second server on the same database would cut
the first's running trials short. So a server holds a lock on its database for
as long as it runs, and one that cannot get it refuses to start. The operating
system (SQLite: an flock on a file beside the database) or the database server
(PostgreSQL: a session advisory lock) releases it when the process ends, however
it ends: a server restarted after a SIGKILL gets it at once.
"""

from __future__ import annotations

import contextlib
import fcntl
from collections.abc import Iterator
from pathlib import Path

import sqlalchemy as sa

from study.storage.database import DatabaseError

ADVISORY_LOCK_KEY = 0x706F696E74616E64
"""PostgreSQL's advisory lock of a pointandgo server on its database (b"pointand", a bigint)."""
IN_USE = (
    "another pointandgo server runs on this study database; one server runs a database's "
    "trials (stop the other, or give this one its own POINTANDGO_DATABASE_URL)"
)


@contextlib.contextmanager
def sole_server(engine: sa.Engine) -> Iterator[None]:
    """Hold the database for this server while the block runs; DatabaseError if another
    server holds it."""
    if engine.dialect.name == "sqlite":
        with _file_lock(Path(str(engine.url.database) + ".server-lock")):
            yield
        return
    with engine.connect() as connection:
        held = connection.execute(sa.text("SELECT pg_try_advisory_lock(:key)"), {"key": ADVISORY_LOCK_KEY})
        if not held.scalar():
            raise DatabaseError(IN_USE)
        try:
            yield
        finally:  # a connection cut (the database restarted) took its lock with it
            with contextlib.suppress(sa.exc.OperationalError, sa.exc.InterfaceError):
                connection.execute(sa.text("SELECT pg_advisory_unlock(:key)"), {"key": ADVISORY_LOCK_KEY})


@contextlib.contextmanager
def _file_lock(path: Path) -> Iterator[None]:
    with path.open("a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise DatabaseError(IN_USE) from None
        yield  # closing the file releases the lock
