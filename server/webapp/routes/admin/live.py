"""Spectating a live trial: an experimenter watches a participant's running trial as it
happens, view-only, with its HUD state.

The view is the participant's session's own viser server, relayed view-only
(server/webapp/routes/viewer.py: only the watcher's camera goes to viser). The HUD is
a JSON poll of the session's state (LiveSession.state(): at most 50 ms old), with the
participant's label and the real system's name, and how the last trial ended. A
spectator opens no input socket and never learns the session's token: it cannot
drive, and it does not count as the participant's page (the trial runner interrupts
a trial whose page has had no driving socket for the grace, whoever watches it).

With several instances, what is watched is addressed as ``<owner>.<participant id>``
(server/instances/names.py), the owner being the instance that runs the trial, so that
the proxy sends the HUD's polls and the view there. The HUD says ``moved`` when the
participant's running trial runs on another instance than the one polled (a new trial
started elsewhere): the page loads again, with the new owner in its addresses.
"""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import HTTPException, Request, WebSocket, status
from fastapi.responses import HTMLResponse
from sqlmodel import Session, col, select

from server.instances.names import routed, split
from server.live.session import LiveSession
from server.trials.runner import TrialRunner
from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.ids import MAX_ID, RowId
from server.webapp.routes.input_socket import HUD_FIELDS, Closing
from server.webapp.routes.viewer import accept_viewer, client_page, watch
from server.webapp.security import admin_router, admin_templates
from study.participants.actions import iso
from study.participants.progress import running_trial
from study.storage.tables import Participant, Study, Trial

router = admin_router(tags=["admin: spectate"])
"""Every route here, the view's websocket included, needs a logged-in experimenter (the
guard refuses a websocket's handshake without one, or from another site)."""

NOT_LIVE = "No trial of this participant is running now."
CLOSE_NOT_LIVE = 4404
"""A watcher's view closes so when there is nothing (or nothing more) to watch."""
TRIAL_ENDED = "The trial has ended."
TRIAL_FIELDS = ("id", "step_key", "block", "kind", "index", "attempt", "task", "system", "seed")
ENDED_FIELDS = ("id", "step_key", "outcome", "outcome_reason", "completion_time_s", "mode_switches", "pauses")


def watched_id(watched: str) -> int | None:
    """The participant id of a watched key ``<owner>.<id>``; None for anything else."""
    parts = split(watched)
    if parts is None or not parts[1].isascii() or not parts[1].isdecimal():
        return None
    return int(parts[1]) if 1 <= int(parts[1]) <= MAX_ID else None


def _watched(watched: str) -> int:
    found = watched_id(watched)
    if found is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"{watched!r} is not <instance>.<participant id>.")
    return found


def _participant(db: Session, participant_id: int) -> Participant:
    participant = db.get(Participant, participant_id)
    if participant is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"There is no participant {participant_id}.")
    return participant


@router.get("/admin/studies/{study_id}/participants/{code}/spectate", response_class=HTMLResponse)
def spectate_page(
    request: Request, study_id: RowId, code: str, db: DatabaseDep, trials: TrialsDep
) -> HTMLResponse:
    study = db.get(Study, study_id)
    query = select(Participant).where(col(Participant.study_id) == study_id, col(Participant.code) == code)
    participant = db.exec(query).first()
    if study is None or participant is None or participant.id is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"Study {study_id} has no participant {code!r}.")
    running = running_trial(db, participant)
    owner = request.app.state.settings.instance if running is None else trials.owner_of(running)
    watched = routed(owner, str(participant.id))
    context = {
        "study": study,
        "participant": participant,
        "hud_url": f"/api/admin/spectate/{watched}",
        "viewer_url": f"/admin/spectate/{watched}/viewer/",
        "participant_url": f"/admin/studies/{study_id}/participants/{code}",
    }
    return admin_templates.TemplateResponse(request, "admin/spectate.html", context)


@router.get("/api/admin/spectate/{watched}")
def spectate_state(watched: str, db: DatabaseDep, trials: TrialsDep, request: Request) -> dict[str, Any]:
    """The HUD: the participant's running trial here (None: none runs here) with its
    session's state, whether it runs on another instance (``moved``), and the last
    trial that ended."""
    participant_id = _watched(watched)
    participant = _participant(db, participant_id)
    session = trials.live(participant.token)
    recent = db.exec(
        select(Trial)
        .where(col(Trial.participant_id) == participant_id)
        .order_by(col(Trial.id).desc())
        .limit(2)
    ).all()
    running = None
    if session is not None and session.trial is not None:
        running = next((t for t in recent if t.id == session.trial.trial_id), None)
    ended = next((t for t in recent if t.outcome != "running"), None)
    elsewhere = next((t for t in recent if t.outcome == "running" and t is not running), None)
    here = request.app.state.settings.instance
    return {
        "participant": {"id": participant.id, "code": participant.code, "status": participant.status},
        "live": running is not None,
        "moved": elsewhere is not None and trials.owner_of(elsewhere) != here,
        "trial": None if running is None or session is None else _running(running, session, trials, request),
        "last_ended": None if ended is None else _ended(ended),
    }


def _running(trial: Trial, session: LiveSession, trials: TrialRunner, request: Request) -> dict[str, Any]:
    state = session.state()
    hud = {key: state[key] for key in HUD_FIELDS} | {"t": round(state["t"], 3)}
    drivers = request.app.state.drivers
    return {key: getattr(trial, key) for key in TRIAL_FIELDS} | {
        "label": trials.label_for(session.token),
        "page_connected": drivers.driving(session.token),
        "state": hud,
    }


def _ended(trial: Trial) -> dict[str, Any]:
    ended = {key: getattr(trial, key) for key in ENDED_FIELDS}
    return ended | {"ended_at": iso(trial.ended_at)}


@router.get("/admin/spectate/{watched}/viewer/", response_class=HTMLResponse)
def spectate_viewer_page(request: Request, watched: str, db: DatabaseDep, trials: TrialsDep) -> HTMLResponse:
    """The running trial's view (its socket is this path without the slash); 404 when no
    trial of the participant runs here: there is nothing to watch."""
    session = trials.live(_participant(db, _watched(watched)).token)
    if session is None or session.trial is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, NOT_LIVE)
    return client_page(request)


@router.websocket("/admin/spectate/{watched}/viewer")
async def spectate_viewer_socket(websocket: WebSocket, watched: str) -> None:
    """The running trial's view, view-only; closed with CLOSE_NOT_LIVE when no trial runs
    here (or once it has ended: the page then reads how from the HUD)."""
    protocol = await accept_viewer(websocket)
    participant_id = watched_id(watched)
    session = None
    if participant_id is not None:
        session = await asyncio.to_thread(_live_session, websocket, participant_id)
    if session is None:
        await websocket.close(code=CLOSE_NOT_LIVE, reason=NOT_LIVE)
        return
    with session.watching():  # the session makes frames while someone watches
        await watch(websocket, protocol, session.viewer_port, Closing(CLOSE_NOT_LIVE, TRIAL_ENDED))


def _live_session(websocket: WebSocket, participant_id: int) -> LiveSession | None:
    with Session(websocket.app.state.engine) as db:
        participant = db.get(Participant, participant_id)
        token = None if participant is None else participant.token
    return None if token is None else websocket.app.state.trials.live(token)
