"""Messages a browser may send on a live session's websocket, validated by pydantic."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from controllers import JoystickSample

Axis = Annotated[float, Field(ge=-1.0, le=1.0, allow_inf_nan=False)]
"""A stick axis after dead-zone handling."""
Button = Literal["mode", "open", "close"]


class InputMessage(BaseModel):
    """The stick and buttons now: ``axes`` are x (right +), y (forward +), twist (ccw +)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["input"]
    axes: tuple[Axis, Axis, Axis]
    buttons: tuple[Button, ...] = ()

    def sample(self) -> JoystickSample:
        x, y, twist = self.axes
        return JoystickSample(x=x, y=y, twist=twist, buttons=frozenset(self.buttons))


class ResetMessage(BaseModel):
    """Start the trial again (a new seeded start pose)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["reset"]
    seed: Annotated[int, Field(ge=0, le=2**31 - 1)] | None = None


ClientMessage = Annotated[InputMessage | ResetMessage, Field(discriminator="type")]
CLIENT_MESSAGE = TypeAdapter(ClientMessage)


def describe(error: ValidationError, whole: str = "message") -> str:
    """A validation error in one line: each field's path and what is wrong with it."""
    return "; ".join(f"{'.'.join(map(str, e['loc'])) or whole}: {e['msg']}" for e in error.errors())
