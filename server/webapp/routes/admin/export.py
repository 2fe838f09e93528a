"""The export's download: ``GET /admin/studies/{study_id}/export.zip``, the study's
export bundle (docs/export.md) as one zip file, for a logged-in experimenter.

The zip is streamed: a thread writes it (ticks.csv page by page, compressed as it
goes, never held whole) into a bounded queue of chunks that the response sends as
they come, so the browser shows the download at once however large the study. The
download is audited (``export.download``) once the whole zip has been written; a
download the browser stops stops the writing and is not audited (nothing went out
whole).
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator

import sqlalchemy as sa
from fastapi import HTTPException, Request, status
from fastapi.responses import StreamingResponse
from sqlmodel import Session

from server.webapp.deps import DatabaseDep
from server.webapp.routes.admin.ids import RowId
from server.webapp.security import CurrentExperimenter, admin_router
from study.accounts.audit import record
from study.export import ExportError, write_zip
from study.export.bundle import AUDIT_ACTION
from study.export.frames import study_for_export
from study.storage.tables import Experimenter, utc_now

router = admin_router(tags=["admin"])

CHUNK_BYTES = 1 << 20
"""The zip goes out in chunks of about this size [bytes]."""
QUEUED_CHUNKS = 8
"""Chunks written ahead of the network at most: the download holds about 8 MB."""


class _StoppedError(Exception):
    """The browser stopped the download: the writer stops too."""


class _ChunkQueue:
    """A file-like sink for ``zipfile`` (written, never sought: zipfile then writes each
    entry's sizes after its data) that hands the bytes on in chunks."""

    def __init__(self) -> None:
        self.chunks: queue.Queue[bytes | BaseException | None] = queue.Queue(QUEUED_CHUNKS)
        self.stopped = threading.Event()
        self._pending = bytearray()

    def write(self, data: bytes) -> int:
        self._pending += data
        if len(self._pending) >= CHUNK_BYTES:
            self._hand_on(bytes(self._pending))
            self._pending.clear()
        return len(data)

    def flush(self) -> None:
        """Nothing: chunks go when they are full, or at the end."""

    def finish(self, error: BaseException | None) -> None:
        if error is None and self._pending:
            self._hand_on(bytes(self._pending))
        self._hand_on(error)

    def _hand_on(self, item: bytes | BaseException | None) -> None:
        while True:
            if self.stopped.is_set():
                raise _StoppedError()
            try:
                self.chunks.put(item, timeout=0.5)
                return
            except queue.Full:
                continue


def _write(engine: sa.Engine, study_id: int, experimenter: Experimenter, sink: _ChunkQueue) -> None:
    """Write the zip into ``sink``, then audit it (in the writer's own database session:
    the request's is closed once the response starts)."""
    error: BaseException | None = None
    try:
        with Session(engine) as db:
            bundle = write_zip(db, study_id, sink)  # type: ignore[arg-type]  # a write-only sink
            record(
                db,
                actor=experimenter,
                action=AUDIT_ACTION,
                study_id=study_id,
                after=bundle.audit_after("download"),
            )
            db.commit()
    except _StoppedError:
        return
    except BaseException as failure:  # said to the response, which ends the download broken
        error = failure
    try:
        sink.finish(error)
    except _StoppedError:
        return


def _chunks(sink: _ChunkQueue) -> Iterator[bytes]:
    """The zip's chunks as the writer hands them on. Ended early (the browser went away),
    it tells the writer to stop, which it does at its next chunk (within 0.5 s), by
    itself: this is not waited for here, since whatever thread ends the iterator (the
    event loop's, or the garbage collector in any thread, the writer's own included)
    must not be held, and a thread cannot wait for itself."""
    try:
        while True:
            item = sink.chunks.get()
            if item is None:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        sink.stopped.set()  # the end, or the browser went away


@router.get(
    "/admin/studies/{study_id}/export.zip",
    response_class=StreamingResponse,
    responses={
        200: {"content": {"application/zip": {}}, "description": "The study's export bundle."},
        404: {"description": "No study has this id."},
    },
)
def export_zip(
    request: Request, study_id: RowId, experimenter: CurrentExperimenter, db: DatabaseDep
) -> StreamingResponse:
    """The study's export bundle as a zip: its CSV files, codebook, study.json and README.txt."""
    try:
        study_for_export(db, study_id)
    except ExportError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from None
    filename = f"pointandgo-study-{study_id}-{utc_now():%Y%m%dT%H%M%SZ}.zip"
    sink = _ChunkQueue()
    writer = threading.Thread(
        target=_write,
        args=(request.app.state.engine, study_id, experimenter, sink),
        name=f"export-{study_id}",
        daemon=True,
    )
    writer.start()
    return StreamingResponse(
        _chunks(sink),
        media_type="application/zip",
        headers={
            "Cache-Control": "no-store",
            "Content-Disposition": f'attachment; filename="{filename}"',
        },
    )
