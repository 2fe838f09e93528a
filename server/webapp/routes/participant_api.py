"""The participant's JSON API, /api/p/{token}: where they are, submitting a step,
starting a trial and how it stands. The participant's pages drive the flow through
it, and so can a simulated participant.

Thin over :mod:`study.participants.progress`: each step kind's body is checked here by type
(strict pydantic, no field that is not the step's), and by value there. Answers
are blind: steps, labels and messages name systems only by their labels (System
A, B, …), and nothing carries another participant's token or a real system name.
Errors: 404 for a link that is not valid, 409 for a step out of turn (the message
names the current one), 422 in one line for a body that cannot be used; none of
them changes anything.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, HTTPException, status
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    StrictBool,
    StrictInt,
    StrictStr,
    StringConstraints,
    ValidationError,
    create_model,
)
from sqlmodel import Session

from scenes import make_task
from server.live.errors import SessionError
from server.trials.runner import RunsElsewhere
from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.messages import describe
from study.errors import AnswerError, StepError
from study.participants import progress
from study.protocol.questionnaires import LIKERT_ITEMS, TLX_SUBSCALES
from study.storage.tables import Participant

Documented = dict[int | str, dict[str, Any]]
NOT_VALID_DOC: Documented = {404: {"description": "The link is not valid (no participant has this token)."}}
OUT_OF_TURN_DOC: Documented = {
    409: {"description": "Not the current step (the message names it), or no trial can start now."}
}
BUSY_DOC: Documented = {503: {"description": "No live session can be opened now: the server is full."}}
router = APIRouter(prefix="/api/p", tags=["participant"], responses=NOT_VALID_DOC)

NOT_VALID = "This link is not valid."
NO_TRIAL = "No trial is running now."
BUSY = "The server is busy: every place for a live robot is taken. Please try again in a minute."


def describe_task(task: str, options: Mapping[str, Any]) -> str:
    """The instruction a participant reads for ``task`` with its scene ``options``."""
    return make_task(task, **options).trial_instruction()


# ---- the input mapping (web/static/input.js: mappingProblems checks the same) ----

MAX_AXIS = 15
MAX_BUTTON = 31
"""The largest gamepad axis and button indices the joystick page offers."""
MAX_DEAD_ZONE = 0.9
"""The largest dead zone [fraction of full deflection], as on the joystick page."""
MAX_BINDINGS = 8
"""Inputs bound to one control, at most."""


def _sign(value: int) -> int:
    if value not in (1, -1):
        raise ValueError("a sign is 1 or -1")
    return value


AxisIndex = Annotated[int, Strict(), Field(ge=0, le=MAX_AXIS)]
ButtonIndex = Annotated[int, Strict(), Field(ge=0, le=MAX_BUTTON)]
Sign = Annotated[int, Strict(), AfterValidator(_sign)]
KeyCode = Annotated[str, Strict(), StringConstraints(pattern=r"^[A-Za-z0-9]{1,32}$")]
"""A KeyboardEvent.code: "KeyM", "Space", "F13"."""


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class KeyBinding(_Body):
    key: KeyCode


class ButtonBinding(_Body):
    button: ButtonIndex


class AxisBinding(_Body):
    """A gamepad axis, as far as it goes the ``sign`` way."""

    axis: AxisIndex
    sign: Sign


Bindings = Annotated[list[KeyBinding | ButtonBinding | AxisBinding], Field(max_length=MAX_BINDINGS)]


class ControlInputs(_Body):
    """Any key, gamepad button or axis per control: each stick direction, and each button."""

    x_plus: Bindings = Field(alias="x+")
    x_minus: Bindings = Field(alias="x-")
    y_plus: Bindings = Field(alias="y+")
    y_minus: Bindings = Field(alias="y-")
    twist_plus: Bindings = Field(alias="twist+")
    twist_minus: Bindings = Field(alias="twist-")
    mode: Bindings
    open: Bindings
    close: Bindings


AxisChoice = tuple[AxisIndex, Sign] | None


class StickAxes(_Body):
    """Each stick control's gamepad axis (index, sign), or None."""

    x: AxisChoice
    y: AxisChoice
    twist: AxisChoice


class GamepadButtons(_Body):
    mode: ButtonIndex | None
    open: ButtonIndex | None
    close: ButtonIndex | None


class InputMapping(_Body):
    """The joystick page's mapping (web/static/input.js); ``inputs`` absent: its default keys."""

    dead_zone: Annotated[float, Strict(), Field(ge=0.0, le=MAX_DEAD_ZONE, allow_inf_nan=False)] = Field(
        alias="deadZone"
    )
    axes: StickAxes
    buttons: GamepadButtons
    twist_buttons: tuple[ButtonIndex, ButtonIndex] | None = Field(alias="twistButtons")
    inputs: ControlInputs | None = None


# ---- the body of each step kind ----


class Acknowledge(_Body):
    """Welcome, tutorial and finish: ``{}``."""


class Consent(_Body):
    consent: StrictBool


class AboutYou(_Body):
    """Every field optional (study.protocol.questionnaires.DEMOGRAPHICS says what each may hold)."""

    age: StrictInt | None = None
    gender: StrictStr | None = None
    handedness: StrictStr | None = None
    robot_experience: StrictStr | None = None
    joystick_experience: StrictStr | None = None


class JoystickCheck(_Body):
    """The mapping in use, or None: the page's preset for the gamepad it sees."""

    mapping: InputMapping | None = None


def _ratings(name: str, keys: tuple[str, ...]) -> type[_Body]:
    fields: dict[str, Any] = {key: (StrictInt, ...) for key in keys}
    return create_model(name, __base__=_Body, **fields)


TlxAnswers = _ratings("TlxAnswers", tuple(subscale.key for subscale in TLX_SUBSCALES))
LikertAnswers = _ratings("LikertAnswers", tuple(item.key for item in LIKERT_ITEMS))


class RankingOrder(_Body):
    order: list[StrictStr]


class PreferenceChoice(_Body):
    choice: StrictStr


BODIES: dict[str, type[_Body]] = {
    "welcome": Acknowledge,
    "consent": Consent,
    "about_you": AboutYou,
    "joystick": JoystickCheck,
    "tutorial": Acknowledge,
    "tlx": TlxAnswers,
    "likert": LikertAnswers,
    "ranking": RankingOrder,
    "preference": PreferenceChoice,
    "finish": Acknowledge,
}
"""Step kind -> its body. A trial step has none: its trial completes it."""

BODY_EXAMPLES = {
    "consent": {"value": {"consent": True}},
    "about_you": {"value": {"age": 34, "handedness": "right"}},
    "joystick": {"value": {"mapping": None}},
    "tlx": {"value": {subscale.key: 50 for subscale in TLX_SUBSCALES}},
    "likert": {"value": {item.key: 4 for item in LIKERT_ITEMS}},
    "ranking": {"value": {"order": ["System B", "System A"]}},
    "preference": {"value": {"choice": "System A"}},
    "acknowledge": {"summary": "welcome, tutorial, finish", "value": {}},
}


def step_answers(kind: str, body: Mapping[str, Any]) -> dict[str, Any]:
    """``body`` checked as a ``kind`` step's (as JSON, strictly), as study.participants.progress takes it."""
    model = BODIES.get(kind)
    if model is None:
        return dict(body)
    checked = model.model_validate_json(json.dumps(body))
    if isinstance(checked, JoystickCheck):
        mapping = checked.mapping
        stored = (
            None if mapping is None else mapping.model_dump(mode="json", by_alias=True, exclude_unset=True)
        )
        return {"mapping": stored, "dead_zone": None if mapping is None else mapping.dead_zone}
    return checked.model_dump(exclude_unset=True)


# ---- what goes back: blind, no private fields ----


class StepPublic(BaseModel):
    key: str
    kind: str
    title: str
    """E.g. "System A: trial 1 of 2" (labels only)."""
    block: int | None
    system: str | None
    """The system's label ("System A"), never its name."""
    task: str | None
    trial_kind: Literal["practice", "recorded", "free"] | None
    index: int | None
    modes: list[str]
    instruction: str | None
    time_limit_s: float | None


class TrialPublic(BaseModel):
    id: int
    kind: str
    outcome: str
    attempt: int


class ParticipantView(BaseModel):
    """Where the participant is: their code, the current step (``number`` of ``total``),
    the labels of the systems, the current step's latest trial, and whether the step
    runs again (``redo``: an experimenter marked its trial invalid)."""

    code: str
    status: str
    number: int
    total: int
    step: StepPublic
    labels: list[str]
    trial: TrialPublic | None
    redo: bool


class TrialStarted(BaseModel):
    """A trial's live session: its input socket and its 3D view."""

    trial: int
    step: str
    input_url: str
    viewer_url: str


class TrialStatus(BaseModel):
    """The running trial; ``live`` is whether its session runs now (else its page
    should start it again, or it is interrupted after the grace period)."""

    trial: int
    step: str
    kind: str
    outcome: str
    attempt: int
    live: bool


# ---- the routes ----


@contextmanager
def _answers_errors() -> Iterator[None]:
    """study's errors that a participant can meet as HTTP answers (their messages name
    steps and labels only). Any other (a study whose stored protocol cannot be used)
    is a fault of the server: its message, which may name systems, goes to the log."""
    try:
        yield
    except progress.UnknownParticipantError:
        raise HTTPException(status.HTTP_404_NOT_FOUND, NOT_VALID) from None
    except AnswerError as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(error)) from None
    except ValidationError as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, describe(error, whole="body")) from None
    except (StepError, progress.TrialError) as error:  # out of turn; a trial that cannot start now
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from None
    except SessionError:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, BUSY) from None


def participant(session: Session, token: str) -> Participant:
    with _answers_errors():
        return progress.participant_by_link(session, token)


@router.get("/{token}")
def where(token: str, session: DatabaseDep) -> ParticipantView:
    """The participant's current step."""
    found = participant(session, token)
    return ParticipantView.model_validate(progress.view(session, found, describe_task))


@router.post("/{token}/steps/{key}", responses=OUT_OF_TURN_DOC)
def submit(
    token: str,
    key: str,
    session: DatabaseDep,
    trials: TrialsDep,
    body: Annotated[dict[str, Any], Body(openapi_examples=BODY_EXAMPLES)],
) -> ParticipantView:
    """Complete step ``key`` with its answers; the new view. A step already done
    stores nothing again (a double submit stores one answer)."""
    found = participant(session, token)
    with _answers_errors():
        steps = progress.participant_plan(session, found)
        done_or_current = {step.key: step.kind for step in steps[: found.step + 1]}
        answers = step_answers(done_or_current[key], body) if key in done_or_current else dict(body)
        if done_or_current.get(key) == "tutorial" and key == steps[found.step].key:
            # Its free practice ends with the step, once the step's checks take this Continue
            # (a refused one leaves whatever runs, running).
            progress.check_step(session, found, key, answers)
            trials.abandon(token)
        return ParticipantView.model_validate(
            progress.complete_step(session, found, key, answers, describe_task)
        )


def trial_urls(token: str) -> tuple[str, str]:
    """The input socket path and the 3D view's URL of the live session ``token`` (the
    view connects to its own socket, viser's default: server/webapp/routes/viewer.py)."""
    return f"/ws/sessions/{token}/input", f"/viewer/{token}/"


@router.post("/{token}/trial", responses={**OUT_OF_TURN_DOC, **BUSY_DOC})
def start(token: str, session: DatabaseDep, trials: TrialsDep) -> TrialStarted:
    """Start the current step's trial (a tutorial's free practice), or join the one
    already running: its live session's input socket and 3D view."""
    found = participant(session, token)
    with _answers_errors():
        key = progress.current_step(session, found).key
        try:
            live = trials.start(token, key)
        except RunsElsewhere as elsewhere:  # its token names the instance the proxy sends it to
            trial_id, session_token = elsewhere.trial_id, elsewhere.token
        else:
            assert live.trial is not None  # the runner opens study trials only
            trial_id, session_token = live.trial.trial_id, live.token
    input_url, viewer_url = trial_urls(session_token)
    return TrialStarted(trial=trial_id, step=key, input_url=input_url, viewer_url=viewer_url)


@router.get(
    "/{token}/trial", responses={404: {"description": "No trial is running, or the link is not valid."}}
)
def trial_status(token: str, session: DatabaseDep, trials: TrialsDep) -> TrialStatus:
    """The participant's running trial; 404 when none runs (it has ended: the view says how)."""
    found = participant(session, token)
    running = progress.running_trial(session, found)
    if running is None or running.id is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, NO_TRIAL)
    return TrialStatus(
        trial=running.id,
        step=running.step_key,
        kind=running.kind,
        outcome=running.outcome,
        attempt=running.attempt,
        live=trials.runs(running),
    )
