"""A participant's input settings (dead zone, speed scale, joystick mapping), set by
the experimenter from the participant's next trial: the page's form and the JSON.
Audited by study.participants.input_settings."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Body, Form, Request
from fastapi.responses import Response
from pydantic import StrictFloat, StrictInt, ValidationError

from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.messages import describe_errors
from server.webapp.routes.admin.forms import find_participant, participant_url, redirect, unprocessable
from server.webapp.routes.admin.ids import RowId
from server.webapp.routes.admin.participant_page import API_PATH, PARTICIPANT_PATH, StrictBody, refused
from server.webapp.routes.participant_api import InputMapping
from server.webapp.security import CurrentExperimenter, admin_router
from study.errors import StudyError
from study.participants.actions import ActionError
from study.participants.input_settings import set_input_settings

router = admin_router(tags=["admin: participants"])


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
    study_id: RowId,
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
        return refused(request, session, trials, study, participant, "input", str(error), values=values)
    return redirect(
        request, participant_url(study_id, code), "Input settings saved: they apply from the next trial."
    )


class InputSettingsBody(StrictBody):
    dead_zone: StrictFloat | StrictInt
    speed_scale: StrictFloat | StrictInt
    mapping: InputMapping | None = None


@router.post(f"{API_PATH}/input-settings")
def input_settings_api(
    study_id: RowId,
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
