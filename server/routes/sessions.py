"""The JSON API of live sessions: create, state, reset, close."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, status
from pydantic import BaseModel, ConfigDict, Field

from server.deps import SessionDep, SessionsDep, open_session
from server.errors import SessionError

router = APIRouter(prefix="/api/sessions", tags=["live sessions"])

Seed = Annotated[int, Field(ge=0, le=2**31 - 1)]


class SessionCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    scene: str
    system: str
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
    noise: bool = True


@router.post("", status_code=status.HTTP_201_CREATED)
def create_session(body: SessionCreate, sessions: SessionsDep) -> SessionPublic:
    session = open_session(sessions, body.scene, body.system, body.seed, body.modes)
    return SessionPublic(
        token=session.token,
        scene=session.scene_name,
        system=session.system_name,
        state_url=f"/api/sessions/{session.token}/state",
        input_url=f"/ws/sessions/{session.token}/input",
    )


@router.get("/{token}/state")
def session_state(session: SessionDep) -> dict[str, object]:
    """The latest control tick, as a `pointandgo drive` line, with the loop's real-time factor."""
    return session.state()


@router.post("/{token}/reset")
def reset_session(body: ResetRequest, session: SessionDep) -> dict[str, object]:
    try:
        return session.reset(seed=body.seed, noise=body.noise)
    except SessionError as error:  # its process ended meanwhile
        raise HTTPException(status.HTTP_410_GONE, str(error)) from None


@router.delete("/{token}", status_code=status.HTTP_204_NO_CONTENT)
def close_session(token: str, sessions: SessionsDep, session: SessionDep) -> None:
    sessions.close(session.token)
