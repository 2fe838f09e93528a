"""The contact a study's consent page gives (study.participants.consent_contact): set
on the study's page, or as JSON; the study's links open once it is set. Every change
is audited (``study.contact``, the contact before and after)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Body, Form, Request
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict

from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.forms import find_study, redirect, study_url, unprocessable
from server.webapp.routes.admin.ids import RowId
from server.webapp.routes.admin.study_page import study_error
from server.webapp.security import CurrentExperimenter, admin_router
from study.errors import StudyError
from study.participants.consent_contact import set_contact

router = admin_router(tags=["admin: studies"])


@router.post("/admin/studies/{study_id}/contact", include_in_schema=False)
def contact_form(
    request: Request,
    study_id: RowId,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    contact: Annotated[str, Form()] = "",
) -> Response:
    """Set the consent page's contact (which opens the study's links)."""
    study = find_study(session, study_id)
    opened = study.contact is None
    try:
        set_contact(session, study, contact, actor=experimenter)
    except StudyError as error:
        return study_error(request, session, trials, study, "contact", str(error), contact_text=contact)
    said = "Contact saved: the consent page gives it" + (
        ", and the participants' links open." if opened else "."
    )
    return redirect(request, f"{study_url(study_id)}#consent-contact", said)


class ContactBody(BaseModel):
    model_config = ConfigDict(extra="forbid")

    contact: str


@router.post("/api/admin/studies/{study_id}/contact")
def contact_api(
    study_id: RowId,
    body: Annotated[ContactBody, Body()],
    session: DatabaseDep,
    experimenter: CurrentExperimenter,
) -> dict[str, Any]:
    """Set the consent page's contact; the contact now."""
    study = find_study(session, study_id)
    with unprocessable():
        set_contact(session, study, body.contact, actor=experimenter)
    return {"id": study.id, "contact": study.contact}
