"""A participant leaving the study: withdrawn at their word or excluded by the
experimenter (their link changes nothing, their data stay, their slot is free), and
their data deleted at their request; the page's forms and the JSON.

A trial still running when its participant is withdrawn or excluded is stored as
abandoned, with why, by the domain's change (and listed in its audit entry); then its
live session is stopped through the trial runner. Before their data are deleted it is
stopped first (the runner stores its end), so that no tick batch arrives for a trial
that is gone.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Body, Form, Request
from fastapi.responses import Response
from pydantic import Field
from sqlmodel import Session

from server.trials.runner import TrialRunner
from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.forms import find_participant, participant_url, redirect, unprocessable
from server.webapp.routes.admin.ids import RowId
from server.webapp.routes.admin.participant_page import API_PATH, PARTICIPANT_PATH, StrictBody, refused
from server.webapp.security import CurrentExperimenter, admin_router
from study.errors import StudyError
from study.participants.data_deletion import delete_data
from study.participants.enrolment import release_slot
from study.participants.invalidation import REASON_MAX
from study.storage.tables import Participant

router = admin_router(tags=["admin: participants"])


def _stop_running(trials: TrialRunner, participant: Participant) -> None:
    """End the participant's trial running on this server (abandoned), its end stored."""
    trials.abandon(participant.token)


@router.post(f"{PARTICIPANT_PATH}/withdraw", include_in_schema=False)
def withdraw_form(
    request: Request,
    study_id: RowId,
    code: str,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    confirm: Annotated[str, Form()] = "",
    reason: Annotated[str, Form()] = "",
) -> Response:
    """The participant withdrew: their link changes nothing, their data stay, their slot is free."""
    return _leave(request, session, trials, experimenter, study_id, code, "withdrawn", confirm, reason)


@router.post(f"{PARTICIPANT_PATH}/exclude", include_in_schema=False)
def exclude_form(
    request: Request,
    study_id: RowId,
    code: str,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    confirm: Annotated[str, Form()] = "",
    reason: Annotated[str, Form()] = "",
) -> Response:
    """Exclude the participant (as withdraw, by the experimenter's decision)."""
    return _leave(request, session, trials, experimenter, study_id, code, "excluded", confirm, reason)


def _leave(
    request: Request,
    session: Session,
    trials: TrialRunner,
    experimenter: Any,
    study_id: int,
    code: str,
    status_name: Any,
    confirm: str,
    reason: str,
) -> Response:
    study, participant = find_participant(session, study_id, code)
    form = "withdraw" if status_name == "withdrawn" else "exclude"
    if confirm != "yes":
        return refused(request, session, trials, study, participant, form, "Tick the box to confirm.")
    try:
        release_slot(
            session, participant, status_name, actor=experimenter, reason=reason.strip()[:REASON_MAX] or None
        )
    except StudyError as error:
        return refused(request, session, trials, study, participant, form, str(error))
    _stop_running(trials, participant)  # its end is stored already: the first end wins
    return redirect(
        request, participant_url(study_id, code), f"{code} is {status_name}; slot {participant.slot} is free."
    )


@router.post(f"{PARTICIPANT_PATH}/delete-data", include_in_schema=False)
def delete_data_form(
    request: Request,
    study_id: RowId,
    code: str,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    confirm_code: Annotated[str, Form()] = "",
    reason: Annotated[str, Form()] = "",
) -> Response:
    """Delete the participant's data at their request (confirmed by typing their code)."""
    study, participant = find_participant(session, study_id, code)
    if confirm_code.strip() != participant.code:
        message = f"Type the participant's code, {participant.code}, to confirm: nothing was deleted."
        return refused(request, session, trials, study, participant, "delete", message)
    try:
        _stop_running(trials, participant)
        counts = delete_data(
            session, participant, actor=experimenter, reason=reason.strip()[:REASON_MAX] or None
        )
    except StudyError as error:
        return refused(request, session, trials, study, participant, "delete", str(error))
    said = ", ".join(f"{n} {name.replace('_', ' ')}" for name, n in counts.items())
    return redirect(request, participant_url(study_id, code), f"{code}'s data were deleted ({said}).")


class LeaveBody(StrictBody):
    reason: str | None = Field(default=None, max_length=REASON_MAX)


@router.post(f"{API_PATH}/withdraw")
def withdraw_api(
    study_id: RowId,
    code: str,
    body: Annotated[LeaveBody, Body()],
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
) -> dict[str, Any]:
    """The participant withdrew (a running trial ends as abandoned); their status and slot."""
    return _leave_api(session, trials, experimenter, study_id, code, "withdrawn", body.reason)


@router.post(f"{API_PATH}/exclude")
def exclude_api(
    study_id: RowId,
    code: str,
    body: Annotated[LeaveBody, Body()],
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
) -> dict[str, Any]:
    """Exclude the participant (a running trial ends as abandoned); their status and slot."""
    return _leave_api(session, trials, experimenter, study_id, code, "excluded", body.reason)


def _leave_api(
    session: Session,
    trials: TrialRunner,
    experimenter: Any,
    study_id: int,
    code: str,
    status_name: Any,
    reason: str | None,
) -> dict[str, Any]:
    _, participant = find_participant(session, study_id, code)
    with unprocessable():
        release_slot(
            session, participant, status_name, actor=experimenter, reason=(reason or "").strip() or None
        )
    _stop_running(trials, participant)
    return {"code": participant.code, "status": participant.status, "slot": participant.slot}
