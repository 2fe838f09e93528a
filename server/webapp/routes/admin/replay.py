"""Replaying a recorded trial in the 3D view: its page, its playback and the playback's
controls and view.

A playback (server/playback/) re-simulates the trial from its seed and logged
joystick samples in a process of its own and shows it through a viser server on
loopback, relayed view-only here. The page's controls call the JSON API below
(CSRF-protected, as every admin POST); each answers the playback's state after it.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request, Response, WebSocket, status
from fastapi.responses import HTMLResponse
from sqlmodel import Session, col, select

from server.playback.clock import (
    MAX_SPEED,
    MIN_SPEED,
    PlaybackInputError,
    seek_refusal,
    shown,
    speed_refusal,
)
from server.playback.process import Playback, PlaybackError
from server.playback.registry import Playbacks, PlaybacksFullError
from server.playback.resimulation import StoredBatch
from server.replay import ReplaySpec
from server.webapp.deps import DatabaseDep
from server.webapp.routes.admin.ids import RowId
from server.webapp.routes.admin.live import CLOSE_NOT_LIVE
from server.webapp.routes.input_socket import Closing
from server.webapp.routes.viewer import NO_VIEWER, accept_viewer, client_page, watch
from server.webapp.security import CurrentExperimenter, admin_router, admin_templates
from study.storage.tables import Participant, Study, TickBatch, Trial, TrialEvent

router = admin_router(tags=["admin: replay"])
"""Every route here, the view's websocket included, needs a logged-in experimenter."""

STILL_RUNNING = "This trial is still running: spectate it instead; it can be replayed once it has ended."
NO_LOG = "This trial has no stored log to replay."
NOT_RUNNING = "This replay is not running (closed, or idle for too long): start it again."


CONTROL_FIELDS: dict[str, tuple[str, ...]] = {"play": (), "pause": (), "seek": ("t_s",), "speed": ("speed",)}
"""The controls a playback takes, each with its one value's field (a seek's time in the
trial [s], a speed in times real time) or none."""

ACTIONS = "play, pause, seek or speed"
NOT_A_CONTROL = 'a control is a JSON object such as {"action": "play"}, not '
UNREADABLE = 'a control is a JSON object such as {"action": "play"}: this body could not be read as JSON'


def _number(value: object) -> float | None:
    """A JSON number as a finite float (None: not a number, or not a finite one)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        number = float(value)
    except OverflowError:  # an integer beyond any float
        return None
    return number if math.isfinite(number) else None


def control_of(body: object, duration_s: float) -> tuple[str, float | None]:
    """A control's action and value from its JSON ``body``; PlaybackInputError, in one
    short sentence that says what the field takes, for a control the playback does not
    take (the same words as the playhead's own refusals)."""
    if not isinstance(body, dict):
        raise PlaybackInputError(NOT_A_CONTROL + shown(body))
    action = body.get("action")
    if not isinstance(action, str) or action not in CONTROL_FIELDS:
        got = f", not {shown(action)}" if "action" in body else ": this one has none"
        raise PlaybackInputError(f"a control's action is {ACTIONS}{got}")
    fields = CONTROL_FIELDS[action]
    for name in body:
        if name != "action" and name not in fields:
            takes = " and ".join(("action", *fields))
            raise PlaybackInputError(f"a {action} control has no field {shown(name)}: only {takes}")
    if not fields:
        return action, None
    name = fields[0]
    number = _number(body.get(name))
    given = shown(body[name]) if name in body else None
    if action == "seek" and (number is None or not 0.0 <= number <= duration_s + 1e-9):
        raise PlaybackInputError(seek_refusal(duration_s, given))
    if action == "speed" and (number is None or not MIN_SPEED <= number <= MAX_SPEED):
        raise PlaybackInputError(speed_refusal(given))
    return action, number


async def _control_body(request: Request) -> object:
    """The control's body as JSON, read here (not by FastAPI's validation, whose refusals
    are pydantic's words), as text like every admin body (a lone surrogate refused)."""
    try:
        return await request.json()
    except (ValueError, RecursionError):  # not JSON, not UTF-8, nested too deep
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, UNREADABLE) from None


def _playbacks(request: Request | WebSocket) -> Playbacks:
    playbacks: Playbacks = request.app.state.playbacks
    return playbacks


def _trial(db: Session, trial_id: int) -> Trial:
    trial = db.get(Trial, trial_id)
    if trial is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"There is no trial {trial_id}.")
    return trial


def _study_of(db: Session, trial: Trial) -> tuple[Participant, Study]:
    participant = db.get(Participant, trial.participant_id)
    assert participant is not None  # a foreign key
    study = db.get(Study, participant.study_id)
    assert study is not None
    return participant, study


@router.get("/admin/trials/{trial_id}/replay", response_class=HTMLResponse)
def replay_page(request: Request, trial_id: RowId, db: DatabaseDep) -> HTMLResponse:
    trial = _trial(db, trial_id)
    participant, study = _study_of(db, trial)
    batches = db.exec(select(col(TickBatch.id)).where(col(TickBatch.trial_id) == trial_id).limit(1)).first()
    events = db.exec(
        select(TrialEvent).where(col(TrialEvent.trial_id) == trial_id).order_by(col(TrialEvent.tick))
    ).all()
    context = {
        "trial": trial,
        "participant": participant,
        "study": study,
        "has_log": batches is not None,
        "running": trial.outcome == "running",
        "events": [{"t_s": e.t, "kind": e.kind, "detail": e.detail} for e in events],
        "participant_url": f"/admin/studies/{study.id}/participants/{participant.code}",
        "spectate_url": f"/admin/studies/{study.id}/participants/{participant.code}/spectate",
        "playback_url": f"/api/admin/trials/{trial_id}/playback",
        "min_speed": MIN_SPEED,
        "max_speed": MAX_SPEED,
    }
    return admin_templates.TemplateResponse(request, "admin/replay.html", context)


@router.post("/api/admin/trials/{trial_id}/playback", status_code=status.HTTP_201_CREATED)
def start_playback(
    request: Request, trial_id: RowId, db: DatabaseDep, experimenter: CurrentExperimenter
) -> dict[str, Any]:
    """Start the experimenter's playback of the trial (or return the one they have open)."""
    trial = _trial(db, trial_id)
    if trial.outcome == "running":
        raise HTTPException(status.HTTP_409_CONFLICT, STILL_RUNNING)
    rows = db.exec(
        select(TickBatch).where(col(TickBatch.trial_id) == trial_id).order_by(col(TickBatch.seq))
    ).all()
    if not rows:
        raise HTTPException(status.HTTP_409_CONFLICT, NO_LOG)
    batches = [StoredBatch(r.seq, r.first_tick, r.n_ticks, r.t_last, r.data) for r in rows]
    assert experimenter.id is not None
    try:
        playback = _playbacks(request).open(experimenter.id, trial_id, ReplaySpec.of_trial(trial), batches)
    except PlaybacksFullError as error:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, str(error)) from None
    except PlaybackError as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(error)) from None
    return _described(playback)


def _described(playback: Playback) -> dict[str, Any]:
    base = f"/api/admin/playbacks/{playback.token}"
    return {
        "token": playback.token,
        "trial_id": playback.trial_id,
        "state_url": base,
        "control_url": f"{base}/control",
        "viewer_url": None if playback.viewer_port is None else f"/admin/playbacks/{playback.token}/viewer/",
        "viewer_socket_path": f"/admin/playbacks/{playback.token}/viewer",
        "state": playback.state(),
    }


def _playback(request: Request, token: str) -> Playback:
    try:
        return _playbacks(request).get(token)
    except PlaybackError:
        raise HTTPException(status.HTTP_404_NOT_FOUND, NOT_RUNNING) from None


@router.get("/api/admin/playbacks/{token}")
def playback_state(request: Request, token: str) -> dict[str, Any]:
    return _playback(request, token).state()


@router.post("/api/admin/playbacks/{token}/control")
def control_playback(
    request: Request, token: str, body: Annotated[object, Depends(_control_body)]
) -> dict[str, Any]:
    """Play, pause, seek (``t_s``) or set the speed (``speed``); the state after it. A
    control the playback does not take is refused (422) in one sentence and changes
    nothing."""
    playback = _playback(request, token)
    try:
        action, value = control_of(body, playback.duration_s)
        return playback.control(action, value)
    except PlaybackInputError as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(error)) from None
    except PlaybackError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from None


@router.delete("/api/admin/playbacks/{token}", status_code=status.HTTP_204_NO_CONTENT)
def close_playback(request: Request, token: str) -> Response:
    try:
        _playbacks(request).close(token)
    except PlaybackError:
        raise HTTPException(status.HTTP_404_NOT_FOUND, NOT_RUNNING) from None
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.get("/admin/playbacks/{token}/viewer/", response_class=HTMLResponse)
def playback_viewer_page(request: Request, token: str) -> HTMLResponse:
    if _playback(request, token).viewer_port is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, NO_VIEWER)
    return client_page(request)


@router.websocket("/admin/playbacks/{token}/viewer")
async def playback_viewer_socket(websocket: WebSocket, token: str) -> None:
    protocol = await accept_viewer(websocket)
    try:
        playback = _playbacks(websocket).get(token)
    except PlaybackError:
        await websocket.close(code=CLOSE_NOT_LIVE, reason=NOT_RUNNING)
        return
    await watch(websocket, protocol, playback.viewer_port, Closing(CLOSE_NOT_LIVE, NOT_RUNNING))
