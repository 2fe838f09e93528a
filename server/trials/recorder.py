"""The one writer of trial logs: each batch of ticks (and its events) in a transaction of its own.

Live sessions run in processes of their own and send their trials' logs over
their pipes (server/live/session.py); the web server's process writes them,
here, in one thread, so that SQLite has one writer at a time and a request
never waits on a log. A batch is committed as it comes (a batch is 0.25 s of a
trial, so a tick is in the database well within a second of running). A batch
given to the Recorder is never dropped: a transient failure (the database
locked or unreachable: OperationalError; a lost connection: InterfaceError) is
retried until it passes; any other failure is logged and the batch kept in
``failed``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque

import sqlalchemy as sa
from sqlmodel import Session, col, select

from server.live.trial_log import Ticks
from study.storage.tables import TickBatch, Trial, TrialEvent

log = logging.getLogger(__name__)

TRANSIENT = (sa.exc.OperationalError, sa.exc.InterfaceError)
"""What a database that is briefly away raises (locked or unreachable: OperationalError;
a lost connection: InterfaceError): worth trying again."""
RETRY_FIRST_S = 0.05
"""The wait before the first retry of a transient failure; it doubles up to RETRY_MAX_S."""
RETRY_MAX_S = 1.0
STATS_KEPT = 100_000
"""Commit times and delays kept for the figures (a 5-minute trial makes 1200 batches)."""


class TrialOverError(Exception):
    """A batch of a trial whose end is stored already."""


class Recorder:
    """Writes the batches it is given, in order, in one thread. Thread-safe."""

    def __init__(self, engine: sa.Engine) -> None:
        self.engine = engine
        self._queue: deque[Ticks] = deque()
        self._busy = False  # a batch taken from the queue and not yet written (or failed)
        self._closing = False
        self._changed = threading.Condition()
        self.failed: list[Ticks] = []
        """Batches that could not be written (each logged with its error), kept for the operator."""
        self.commit_s: deque[float] = deque(maxlen=STATS_KEPT)
        """Wall time of each batch's transaction [s]."""
        self.delay_s: deque[float] = deque(maxlen=STATS_KEPT)
        """From each batch's first tick to its commit [s] (the oldest sample's wait)."""
        self._thread = threading.Thread(target=self._run, name="trial-recorder", daemon=True)
        self._thread.start()

    def put(self, batch: Ticks) -> None:
        """Queue a batch to be written (never blocks: the live session's reader calls it)."""
        with self._changed:
            if self._closing:
                raise RuntimeError("the recorder is closed: nothing more can be written")
            self._queue.append(batch)
            self._changed.notify_all()

    def flush(self, timeout_s: float = 5.0, trial_id: int | None = None) -> bool:
        """Wait until every batch put so far (of ``trial_id``'s trial only, if given) is
        written (or failed); False if that took longer than ``timeout_s``. (The batch
        being written stays first in the queue until it is.)"""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while any(trial_id in (None, batch.trial_id) for batch in self._queue):
                left = deadline - time.monotonic()
                if left <= 0.0 or not self._thread.is_alive():
                    return False
                self._changed.wait(left)
        return True

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is queued (retrying at most ``timeout_s``), then stop; a batch still
        unwritten then is logged and kept in ``failed``."""
        self.flush(timeout_s)
        with self._changed:
            self._closing = True
            self._changed.notify_all()
        self._thread.join(timeout_s)
        with self._changed:
            for batch in self._queue:
                log.error(
                    "trial %s: tick batch %s was not written before the recorder closed",
                    batch.trial_id,
                    batch.seq,
                )
                self.failed.append(batch)
            self._queue.clear()

    def _run(self) -> None:
        while True:
            with self._changed:
                while not self._queue and not self._closing:
                    self._changed.wait()
                if not self._queue:
                    return
                batch = self._queue[0]
                self._busy = True
            written = self._write_until_done(batch)
            with self._changed:
                if written:
                    self._queue.popleft()
                self._busy = False
                self._changed.notify_all()
            if not written and self._closing:
                return

    def _write_until_done(self, batch: Ticks) -> bool:
        """Write the batch, retrying transient failures; False only if the recorder
        closes while the database still fails (the batch stays queued)."""
        wait_s = RETRY_FIRST_S
        while True:
            try:
                self._write(batch)
                return True
            except TRANSIENT as error:
                log.warning(
                    "trial %s: tick batch %s not written yet (%s); retrying", batch.trial_id, batch.seq, error
                )
            except TrialOverError as error:
                log.warning("trial %s: tick batch %s kept, not stored: %s", batch.trial_id, batch.seq, error)
                self.failed.append(batch)
                return True
            except Exception:
                if not self._already_written(batch):
                    log.exception(
                        "trial %s: tick batch %s cannot be written; kept", batch.trial_id, batch.seq
                    )
                    self.failed.append(batch)
                return True
            with self._changed:
                if self._closing:
                    return False
                self._changed.wait(wait_s)
            wait_s = min(2 * wait_s, RETRY_MAX_S)

    def _write(self, batch: Ticks) -> None:
        began = time.monotonic()
        with Session(self.engine) as session:
            version = self._running_trials_version(session, batch.trial_id)
            session.add(
                TickBatch(
                    trial_id=batch.trial_id,
                    preset_version=version,
                    seq=batch.seq,
                    first_tick=batch.first_tick,
                    n_ticks=batch.n,
                    t_first=batch.t_first,
                    t_last=batch.t_last,
                    data=batch.blob,
                )
            )
            session.add_all(
                TrialEvent(
                    trial_id=batch.trial_id,
                    preset_version=version,
                    tick=event["tick"],
                    t=event["t"],
                    kind=event["kind"],
                    detail=event["detail"],
                )
                for event in batch.events
            )
            session.commit()
        done = time.monotonic()
        self.commit_s.append(done - began)
        self.delay_s.append(done - batch.first_tick_s)

    def _running_trials_version(self, session: Session, trial_id: int) -> str:
        """The preset version of the trial, which must still run: its row is held (shared)
        until the batch is committed, so that no end is stored between. A batch of a trial
        that has ended is refused (TrialOverError): another instance ended it, this one
        having been deemed gone (a long stall), and the first end stays the trial's."""
        query = select(Trial.outcome, Trial.preset_version).where(col(Trial.id) == trial_id)
        if session.get_bind().dialect.name == "postgresql":
            query = query.with_for_update(read=True)
        found = session.exec(query).first()
        if found is None:
            raise LookupError(f"there is no trial {trial_id} to record ticks of")
        outcome, version = found
        if outcome != "running":
            raise TrialOverError(f"it arrived after the trial's end ({outcome}) was stored")
        return version

    def _already_written(self, batch: Ticks) -> bool:
        """Whether the same batch is stored already (a commit whose success was not
        reported, then retried): then nothing is lost."""
        try:
            with Session(self.engine) as session:
                query = select(TickBatch.data).where(
                    TickBatch.trial_id == batch.trial_id, TickBatch.seq == batch.seq
                )
                return session.exec(query).first() == batch.blob
        except sa.exc.SQLAlchemyError:
            return False
