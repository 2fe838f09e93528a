"""Adding participants to a study (freed Latin-square slots first), from its page's
form and as JSON. Every one enrolled is audited (study.participants.enrolment)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Body, Form, Request, status
from fastapi.responses import Response
from pydantic import BaseModel, Field

from server.protocols import study_runnable
from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.forms import (
    find_study,
    participant_link,
    redirect,
    study_url,
    unprocessable,
    whole_number,
)
from server.webapp.routes.admin.ids import RowId
from server.webapp.routes.admin.study_page import study_error
from server.webapp.security import CurrentExperimenter, admin_router
from study.errors import StudyError
from study.participants.enrolment import MAX_PARTICIPANTS, enrol_many

router = admin_router(tags=["admin: studies"])


class AddParticipants(BaseModel):
    count: int = Field(ge=1, le=MAX_PARTICIPANTS, strict=True)


@router.post("/admin/studies/{study_id}/participants", include_in_schema=False)
def add_participants_form(
    request: Request,
    study_id: RowId,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    count: Annotated[str, Form()] = "1",
) -> Response:
    """Enrol more participants (freed slots first)."""
    study = find_study(session, study_id)
    try:
        study_runnable(study)
        enrolled = enrol_many(session, study, whole_number(count), actor=experimenter)
    except (StudyError, ValueError) as error:
        return study_error(request, session, trials, study, "add", str(error), add_count=count)
    codes = ", ".join(participant.code for participant in enrolled)
    return redirect(request, study_url(study_id), f"Added {len(enrolled)}: {codes}.")


@router.post("/api/admin/studies/{study_id}/participants", status_code=status.HTTP_201_CREATED)
def add_participants_api(
    request: Request,
    study_id: RowId,
    body: Annotated[AddParticipants, Body()],
    session: DatabaseDep,
    experimenter: CurrentExperimenter,
) -> list[dict[str, str]]:
    """Enrol ``count`` participants; their codes and links."""
    study = find_study(session, study_id)
    with unprocessable():
        study_runnable(study)
        enrolled = enrol_many(session, study, body.count, actor=experimenter)
    return [{"code": p.code, "link": participant_link(request, p)} for p in enrolled]
