"""Closing a study (asked to confirm): it enrols nobody any more, its links say it is
closed, and a trial running then is stored as abandoned, audited with the close
(study.participants.closing), then its live session is stopped. The page's form and
the JSON."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Form, Request
from fastapi.responses import Response
from sqlmodel import Session

from server.trials.runner import TrialRunner
from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.forms import find_study, redirect, study_url, unprocessable
from server.webapp.routes.admin.ids import RowId
from server.webapp.routes.admin.study_page import study_error
from server.webapp.security import CurrentExperimenter, admin_router
from study.errors import StudyError
from study.participants.actions import iso
from study.participants.closing import close_study
from study.participants.overview import progress_of
from study.storage.tables import Study

router = admin_router(tags=["admin: studies"])


@router.post("/admin/studies/{study_id}/close", include_in_schema=False)
def close_form(
    request: Request,
    study_id: RowId,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    confirm: Annotated[str, Form()] = "",
) -> Response:
    """Close the study (asked to confirm): it enrols nobody any more, and its links say it is closed."""
    study = find_study(session, study_id)
    if confirm != "yes":
        return study_error(
            request, session, trials, study, "close", "Tick the box to confirm closing the study."
        )
    try:
        _close(session, trials, study, experimenter)
    except StudyError as error:
        return study_error(request, session, trials, study, "close", str(error))
    return redirect(request, study_url(study_id), f"Study {study_id} is closed.")


def _close(session: Session, trials: TrialRunner, study: Study, experimenter: Any) -> Study:
    """Close the study; a trial running then is stored as abandoned (the study was
    closed, audited with the close), then its live session is stopped."""
    running = [row.participant.token for row in progress_of(session, study) if row.running is not None]
    closed = close_study(session, study, actor=experimenter)
    for token in running:
        trials.abandon(token)  # its end is stored already: the first end wins
    return closed


@router.post("/api/admin/studies/{study_id}/close")
def close_api(
    study_id: RowId, session: DatabaseDep, trials: TrialsDep, experimenter: CurrentExperimenter
) -> dict[str, Any]:
    """Close the study; when it closed."""
    study = find_study(session, study_id)
    with unprocessable():
        _close(session, trials, study, experimenter)
    return {"id": study.id, "closed_at": iso(study.closed_at)}
