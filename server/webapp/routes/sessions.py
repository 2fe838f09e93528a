"""The JSON API of the sandbox's live sessions: create, state, reset, close.

A study trial's session is not found here (404): its state names the real
system, and a reset or a close would cut its trial short."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Depends, HTTPException, Request, status
from pydantic import BaseModel, ConfigDict, StrictBool, StrictStr

from server.live.errors import SessionError
from server.webapp.deps import SandboxSessionDep, SessionsDep, open_session, sandbox_on
from server.webapp.messages import Seed

router = APIRouter(prefix="/api/sessions", tags=["live sessions"])


class SessionCreate(BaseModel):
    """Strict, as everything from the wire: names are strings, a seed an integer."""

    model_config = ConfigDict(extra="forbid")

    scene: StrictStr
    system: StrictStr
    seed: Seed | None = None
    modes: tuple[Literal["translation", "rotation"], ...] = ("translation", "rotation")


class SessionPublic(BaseModel):
    token: str
    scene: str
    system: str
    state_url: str
    input_url: str


class ResetRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    seed: Seed | None = None
    noise: StrictBool = True


@router.post("", status_code=status.HTTP_201_CREATED, dependencies=[Depends(sandbox_on)])
def create_session(body: SessionCreate, request: Request) -> SessionPublic:
    """A new live session (refused, 403, when the settings switch the sandbox off:
    then only a study starts sessions; 429 when the client's address holds its most,
    503 when the sandbox's places are taken)."""
    session = open_session(request, body.scene, body.system, body.seed, body.modes)
    return SessionPublic(
        token=session.token,
        scene=session.scene_name,
        system=session.system_name,
        state_url=f"/api/sessions/{session.token}/state",
        input_url=f"/ws/sessions/{session.token}/input",
    )


@router.get("/{token}/state")
def session_state(session: SandboxSessionDep) -> dict[str, object]:
    """The latest control tick, as a `pointandgo drive` line, with the loop's real-time
    factor. Reading it does not keep the session from closing as idle."""
    return session.state()


@router.post("/{token}/reset")
def reset_session(body: ResetRequest, session: SandboxSessionDep) -> dict[str, object]:
    session.touch()  # a reset drives the session
    try:
        return session.reset(seed=body.seed, noise=body.noise)
    except SessionError as error:  # its process ended meanwhile
        raise HTTPException(status.HTTP_410_GONE, str(error)) from None


@router.delete("/{token}", status_code=status.HTTP_204_NO_CONTENT)
def close_session(sessions: SessionsDep, session: SandboxSessionDep) -> None:
    sessions.close(session.token)
