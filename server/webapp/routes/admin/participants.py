"""One participant, for the experimenter: their link (copyable, with a QR code), where
they are, their input settings, their trials (replay, mark invalid), notes, and
withdrawing, excluding or deleting their data; the same actions as JSON.

A trial still running when its participant is withdrawn or excluded is stored as
abandoned, with why, by the domain's change (and listed in its audit entry); then its
live session is stopped through the trial runner. Before their data are deleted it is
stopped first (the runner stores its end), so that no tick batch arrives for a trial
that is gone.
"""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import Body, Form, Request, status
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt, ValidationError
from sqlmodel import Session, col, select

from server.trials.runner import TrialRunner
from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.messages import describe_errors
from server.webapp.routes.admin.forms import (
    find_participant,
    not_found,
    page,
    participant_link,
    participant_url,
    qr_svg,
    redirect,
    unprocessable,
)
from server.webapp.routes.admin.studies import progress_public
from server.webapp.routes.participant_api import InputMapping
from server.webapp.security import CurrentExperimenter, admin_router
from study.errors import StudyError
from study.participants.actions import ActionError
from study.participants.data_deletion import delete_data
from study.participants.enrolment import release_slot
from study.participants.input_settings import set_input_settings
from study.participants.invalidation import INVALIDATED_KINDS, REASON_MAX, invalidate_trial
from study.participants.notes import add_note, notes_of
from study.participants.overview import progress_of_one
from study.participants.participant_state import participant_plan
from study.participants.steps import MAX_DEAD_ZONE
from study.participants.trials import ADVANCING_OUTCOMES
from study.protocol.flow import system_labels
from study.storage.tables import NOTE_TEXT_MAX, Participant, Study, Trial

router = admin_router(tags=["admin: participants"])

PARTICIPANT_PATH = "/admin/studies/{study_id}/participants/{code}"
API_PATH = "/api/admin/studies/{study_id}/participants/{code}"


# ---- the page ----


def _trials(session: Session, participant: Participant) -> list[Trial]:
    return list(
        session.exec(select(Trial).where(col(Trial.participant_id) == participant.id).order_by(col(Trial.id)))
    )


def _context(
    request: Request,
    session: Session,
    trials: TrialRunner,
    study: Study,
    participant: Participant,
    **extra: Any,
) -> dict[str, Any]:
    link = participant_link(request, participant)
    progress = progress_public(request, trials, progress_of_one(session, study, participant))
    return {
        "study": study,
        "participant": participant,
        "progress": progress,
        "link": link,
        "qr": None if participant.data_deleted_at else qr_svg(link, f"QR code of {participant.code}'s link"),
        "labels": system_labels(participant.system_order),
        "plan_length": len(participant_plan(session, participant)),
        "trials": _trials(session, participant),
        "invalidatable_kinds": INVALIDATED_KINDS,
        "finished_outcomes": ADVANCING_OUTCOMES,
        "notes": notes_of(session, participant),
        "values": {
            "dead_zone": participant.dead_zone,
            "speed_scale": participant.speed_scale,
            "mapping": "" if participant.mapping is None else json.dumps(participant.mapping, indent=1),
        },
        "max_dead_zone": MAX_DEAD_ZONE,
        "note_max": NOTE_TEXT_MAX,
        "reason_max": REASON_MAX,
        "left": participant.status in ("withdrawn", "excluded"),
        "deleted": participant.data_deleted_at is not None,
        "errors": {},
        **extra,
    }


@router.get(PARTICIPANT_PATH, include_in_schema=False)
def participant_page(
    request: Request, study_id: int, code: str, session: DatabaseDep, trials: TrialsDep
) -> Response:
    """A participant: link and QR code, progress, input settings, trials, notes, actions."""
    study, participant = find_participant(session, study_id, code)
    return page(request, "admin/participant.html", _context(request, session, trials, study, participant))


def _refused(
    request: Request,
    session: Session,
    trials: TrialRunner,
    study: Study,
    participant: Participant,
    form: str,
    error: str,
    **extra: Any,
) -> Response:
    session.refresh(participant)
    context = _context(request, session, trials, study, participant, errors={form: error}, **extra)
    return page(request, "admin/participant.html", context, status.HTTP_422_UNPROCESSABLE_CONTENT)


# ---- input settings ----


def _mapping(text: str) -> dict[str, Any] | None:
    """The mapping typed on the form (the joystick page's JSON), checked as the
    joystick step checks it; blank: None (the page's default for the gamepad it sees)."""
    if not text.strip():
        return None
    try:
        checked = InputMapping.model_validate_json(text)
    except ValidationError as error:
        problems = error.errors(include_url=False)
        inside = [{**problem, "loc": ("mapping", *problem["loc"])} for problem in problems]
        raise ActionError(describe_errors(inside, whole="mapping")) from None
    return checked.model_dump(mode="json", by_alias=True, exclude_unset=True)


def _float(name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ActionError(f"{name}: a number, got {text.strip()[:40]!r}") from None


@router.post(f"{PARTICIPANT_PATH}/input-settings", include_in_schema=False)
def input_settings_form(
    request: Request,
    study_id: int,
    code: str,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    dead_zone: Annotated[str, Form()] = "",
    speed_scale: Annotated[str, Form()] = "",
    mapping: Annotated[str, Form()] = "",
) -> Response:
    """Set the dead zone, speed scale and mapping (from the participant's next trial)."""
    study, participant = find_participant(session, study_id, code)
    try:
        set_input_settings(
            session,
            participant,
            dead_zone=_float("dead_zone", dead_zone),
            speed_scale=_float("speed_scale", speed_scale),
            mapping=_mapping(mapping),
            actor=experimenter,
        )
    except StudyError as error:
        values = {"dead_zone": dead_zone, "speed_scale": speed_scale, "mapping": mapping}
        return _refused(request, session, trials, study, participant, "input", str(error), values=values)
    return redirect(
        request, participant_url(study_id, code), "Input settings saved: they apply from the next trial."
    )


# ---- leaving, deleting data ----


def _stop_running(trials: TrialRunner, participant: Participant) -> None:
    """End the participant's trial running on this server (abandoned), its end stored."""
    trials.abandon(participant.token)


@router.post(f"{PARTICIPANT_PATH}/withdraw", include_in_schema=False)
def withdraw_form(
    request: Request,
    study_id: int,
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
    study_id: int,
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
        return _refused(request, session, trials, study, participant, form, "Tick the box to confirm.")
    try:
        release_slot(
            session, participant, status_name, actor=experimenter, reason=reason.strip()[:REASON_MAX] or None
        )
    except StudyError as error:
        return _refused(request, session, trials, study, participant, form, str(error))
    _stop_running(trials, participant)  # its end is stored already: the first end wins
    return redirect(
        request, participant_url(study_id, code), f"{code} is {status_name}; slot {participant.slot} is free."
    )


@router.post(f"{PARTICIPANT_PATH}/delete-data", include_in_schema=False)
def delete_data_form(
    request: Request,
    study_id: int,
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
        return _refused(request, session, trials, study, participant, "delete", message)
    try:
        _stop_running(trials, participant)
        counts = delete_data(
            session, participant, actor=experimenter, reason=reason.strip()[:REASON_MAX] or None
        )
    except StudyError as error:
        return _refused(request, session, trials, study, participant, "delete", str(error))
    said = ", ".join(f"{n} {name.replace('_', ' ')}" for name, n in counts.items())
    return redirect(request, participant_url(study_id, code), f"{code}'s data were deleted ({said}).")


# ---- notes ----


@router.post(f"{PARTICIPANT_PATH}/notes", include_in_schema=False)
def note_form(
    request: Request,
    study_id: int,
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
        return _refused(request, session, trials, study, participant, "note", str(error), note_text=text)
    return redirect(request, f"{participant_url(study_id, code)}#notes", "Note added.")


# ---- invalidating a trial ----


def _trial_owner(session: Session, trial_id: int) -> tuple[Trial, Study, Participant]:
    with not_found():
        trial = session.get(Trial, trial_id)
        if trial is None:
            raise ActionError(f"no trial has id {trial_id}")
        participant = session.get(Participant, trial.participant_id)
        assert participant is not None  # the foreign key
        study = session.get(Study, participant.study_id)
        assert study is not None  # the foreign key
    return trial, study, participant


@router.post("/admin/trials/{trial_id}/invalidate", include_in_schema=False)
def invalidate_form(
    request: Request,
    trial_id: int,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    reason: Annotated[str, Form()] = "",
) -> Response:
    """Mark a finished trial invalid (a reason is required) and queue its step again."""
    trial, study, participant = _trial_owner(session, trial_id)
    try:
        invalidate_trial(session, trial_id, reason, actor=experimenter)
    except StudyError as error:
        session.refresh(trial)
        # Said beside the trial's form, or at the top when the trial has no form
        # (already invalid, say: the browser resent the form; or a free practice).
        has_form = trial.kind in INVALIDATED_KINDS and trial.outcome in ADVANCING_OUTCOMES
        where = f"invalidate-{trial_id}" if has_form else "page"
        message = f"Trial {trial_id} was not marked invalid: {error}." if not has_form else str(error)
        return _refused(request, session, trials, study, participant, where, message, invalid_reason=reason)
    session.refresh(participant)
    queued = (
        f"its step {trial.step_key} runs again next"
        if trial.step_key in participant.redo_steps
        else "nothing is queued (the participant has left, or the study is closed)"
    )
    url = participant_url(participant.study_id, participant.code)
    return redirect(request, f"{url}#trials", f"Trial {trial_id} is marked invalid; {queued}.")


# ---- JSON ----


class _Json(BaseModel):
    model_config = ConfigDict(extra="forbid")


class InputSettingsBody(_Json):
    dead_zone: StrictFloat | StrictInt
    speed_scale: StrictFloat | StrictInt
    mapping: InputMapping | None = None


class NoteBody(_Json):
    text: str = Field(max_length=NOTE_TEXT_MAX * 2)


class ReasonBody(_Json):
    reason: str = Field(max_length=REASON_MAX * 2)


class LeaveBody(_Json):
    reason: str | None = Field(default=None, max_length=REASON_MAX)


@router.get(API_PATH)
def participant_api(
    request: Request, study_id: int, code: str, session: DatabaseDep, trials: TrialsDep
) -> dict[str, Any]:
    """One participant's progress (as in the study's list)."""
    study, participant = find_participant(session, study_id, code)
    return progress_public(request, trials, progress_of_one(session, study, participant))


@router.post(f"{API_PATH}/input-settings")
def input_settings_api(
    study_id: int,
    code: str,
    body: Annotated[InputSettingsBody, Body()],
    session: DatabaseDep,
    experimenter: CurrentExperimenter,
) -> dict[str, Any]:
    """Set the input settings; the settings now."""
    _, participant = find_participant(session, study_id, code)
    mapping = (
        None
        if body.mapping is None
        else body.mapping.model_dump(mode="json", by_alias=True, exclude_unset=True)
    )
    with unprocessable():
        set_input_settings(
            session,
            participant,
            dead_zone=body.dead_zone,
            speed_scale=body.speed_scale,
            mapping=mapping,
            actor=experimenter,
        )
    return {
        "dead_zone": participant.dead_zone,
        "speed_scale": participant.speed_scale,
        "mapping": participant.mapping,
    }


@router.post(f"{API_PATH}/notes", status_code=status.HTTP_201_CREATED)
def note_api(
    study_id: int,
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


@router.post(f"{API_PATH}/withdraw")
def withdraw_api(
    study_id: int,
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
    study_id: int,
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


@router.post("/api/admin/trials/{trial_id}/invalidate")
def invalidate_api(
    trial_id: int,
    body: Annotated[ReasonBody, Body()],
    session: DatabaseDep,
    experimenter: CurrentExperimenter,
) -> dict[str, Any]:
    """Mark a finished trial invalid and queue its step again; the participant's queue."""
    _, _, participant = _trial_owner(session, trial_id)
    with unprocessable():
        trial = invalidate_trial(session, trial_id, body.reason, actor=experimenter)
    session.refresh(participant)
    return {"trial": trial.id, "outcome": trial.outcome, "redo_steps": list(participant.redo_steps)}
