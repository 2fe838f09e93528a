"""The export's download: ``GET /admin/studies/{study_id}/export.zip``, the study's
export bundle (docs/export.md) as one zip file, for a logged-in experimenter.

The zip is written to a temporary file (ticks.csv streamed into it, page by page,
never held whole), sent, and removed once the response has gone out. Every
download is audited (``export.download``). The handler is synchronous: FastAPI
runs it in its thread pool, so a large study's export never blocks the event loop.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from fastapi import HTTPException, status
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask

from server.webapp.deps import DatabaseDep
from server.webapp.security import CurrentExperimenter, admin_router
from study.accounts.audit import record
from study.export import ExportError, write_zip
from study.export.bundle import AUDIT_ACTION
from study.export.frames import study_for_export

router = admin_router(tags=["admin"])


@router.get(
    "/admin/studies/{study_id}/export.zip",
    response_class=FileResponse,
    responses={
        200: {"content": {"application/zip": {}}, "description": "The study's export bundle."},
        404: {"description": "No study has this id."},
    },
)
def export_zip(study_id: int, experimenter: CurrentExperimenter, db: DatabaseDep) -> FileResponse:
    """The study's export bundle as a zip: its CSV files, codebook, study.json and README.txt."""
    try:
        study_for_export(db, study_id)
    except ExportError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from None
    handle, name = tempfile.mkstemp(prefix="pointandgo-export-", suffix=".zip")
    path = Path(name)
    try:
        with os.fdopen(handle, "wb") as out:
            bundle = write_zip(db, study_id, out)
        record(
            db,
            actor=experimenter,
            action=AUDIT_ACTION,
            study_id=study_id,
            after=bundle.audit_after("download"),
        )
        db.commit()
    except BaseException:
        path.unlink(missing_ok=True)
        raise
    return FileResponse(
        path,
        media_type="application/zip",
        filename=f"pointandgo-study-{study_id}-{bundle.exported_at:%Y%m%dT%H%M%SZ}.zip",
        headers={"Cache-Control": "no-store"},
        background=BackgroundTask(path.unlink, missing_ok=True),
    )
