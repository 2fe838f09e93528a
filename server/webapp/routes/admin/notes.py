"""Notes on a participant (what happened in a session, why someone was excluded),
added from their page's form and as JSON; audited by study.participants.notes."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Body, Form, Request, status
from fastapi.responses import Response
from pydantic import Field

from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.forms import find_participant, participant_url, redirect, unprocessable
from server.webapp.routes.admin.ids import RowId
from server.webapp.routes.admin.participant_page import API_PATH, PARTICIPANT_PATH, StrictBody, refused
from server.webapp.security import CurrentExperimenter, admin_router
from study.errors import StudyError
from study.participants.notes import add_note
from study.storage.tables import NOTE_TEXT_MAX

router = admin_router(tags=["admin: participants"])


@router.post(f"{PARTICIPANT_PATH}/notes", include_in_schema=False)
def note_form(
    request: Request,
    study_id: RowId,
    code: str,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    text: Annotated[str, Form()] = "",
) -> Response:
    """Add a note on the participant."""
    study, participant = find_participant(session, study_id, code)
    try:
        add_note(session, participant, text, actor=experimenter)
    except StudyError as error:
        return refused(request, session, trials, study, participant, "note", str(error), note_text=text)
    return redirect(request, f"{participant_url(study_id, code)}#notes", "Note added.")


class NoteBody(StrictBody):
    text: str = Field(max_length=NOTE_TEXT_MAX * 2)


@router.post(f"{API_PATH}/notes", status_code=status.HTTP_201_CREATED)
def note_api(
    study_id: RowId,
    code: str,
    body: Annotated[NoteBody, Body()],
    session: DatabaseDep,
    experimenter: CurrentExperimenter,
) -> dict[str, Any]:
    """Add a note; the note's id."""
    _, participant = find_participant(session, study_id, code)
    with unprocessable():
        note = add_note(session, participant, body.text, actor=experimenter)
    return {"id": note.id, "author": note.author, "created_at": note.created_at.isoformat()}
