"""Whether this instance serves: its name, and its database answering. For the
container's health check and the proxy (docs/deployment.md); it says nothing else."""

from __future__ import annotations

import sqlalchemy as sa
from fastapi import APIRouter, HTTPException, Request, status

from server.trials.recorder import TRANSIENT

router = APIRouter(tags=["health"])

DATABASE_AWAY = "the study database does not answer"


@router.get("/healthz", responses={503: {"description": "The study database does not answer."}})
def healthz(request: Request) -> dict[str, str]:
    """200 with this instance's name while it serves and its database answers."""
    try:
        with request.app.state.engine.connect() as connection:
            connection.execute(sa.text("SELECT 1"))
    except TRANSIENT:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, DATABASE_AWAY) from None
    return {"status": "ok", "instance": request.app.state.settings.instance}
