"""Messages a browser may send on a live session's websocket, validated strictly by
pydantic: numbers must be JSON numbers (no strings, no booleans), integers integers."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, TypeAdapter, ValidationError

from controllers import JoystickSample
from server.live.client_report import ClientReport

Axis = Annotated[float, Strict(), Field(ge=-1.0, le=1.0, allow_inf_nan=False)]
"""A stick axis after dead-zone handling (strict: an integer is a number, true is not)."""
Button = Literal["mode", "open", "close"]
Seed = Annotated[int, Strict(), Field(ge=0, le=2**31 - 1)]
"""The seed of a trial's start pose (strict: 7, not "7", 7.0 or true)."""
MAX_SEND_HZ = 1000.0
"""Input rates a page may report (it sends at about 60 Hz)."""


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
    seed: Seed | None = None


class ClientMessage(BaseModel):
    """The page about itself, about once a second: the rate it sent input at over its
    last second [Hz], whether it has lowered its 3D view's cost, and how it lays out
    its two views (server/live/client_report.py LAYOUTS; optional)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["client"]
    send_hz: Annotated[float, Strict(), Field(ge=0.0, le=MAX_SEND_HZ, allow_inf_nan=False)]
    view_reduced: Annotated[bool, Strict()]
    layout: Literal["inset", "enlarged", "swapped"] | None = None

    def report(self) -> ClientReport:
        return ClientReport(self.send_hz, self.view_reduced, self.layout)


class ShownMessage(BaseModel):
    """The page's 3D view has drawn its first frames: the participant can see the scene,
    and a study trial's clock starts (server/live/loop.py). The page sends it once each
    time its view loads, and no input before."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["view_shown"]


AnyPageMessage = InputMessage | ResetMessage | ClientMessage | ShownMessage
PageMessage = Annotated[AnyPageMessage, Field(discriminator="type")]
PAGE_MESSAGE: TypeAdapter[AnyPageMessage] = TypeAdapter(PageMessage)


def describe(error: ValidationError, whole: str = "message") -> str:
    """A validation error in one short line (see describe_errors)."""
    return describe_errors(error.errors(include_url=False), whole)


def describe_errors(errors: Sequence[Mapping[str, Any]], whole: str = "message") -> str:
    """Validation errors in one short line: each field's path and what is wrong with
    it. Never the input itself (a value, a tag, or the name of a field that should
    not be there), so that the answer stays short and safe to show."""
    problems = []
    for error in errors:
        path = [str(part) for part in error["loc"]]
        if error["type"] == "extra_forbidden":
            path, problem = path[:-1], "has a field that is not allowed"
        elif error["type"] == "union_tag_invalid":  # its message quotes the tag sent
            expected = error.get("ctx", {}).get("expected_tags", "the known types")
            path, problem = [*path, "type"], f"should be one of {expected}"
        else:
            problem = str(error["msg"])
        problems.append(f"{'.'.join(path) or whole}: {problem}")
    unique = list(dict.fromkeys(problems))
    more = f" (and {len(unique) - MAX_PROBLEMS} more)" if len(unique) > MAX_PROBLEMS else ""
    return "; ".join(unique[:MAX_PROBLEMS]) + more


MAX_PROBLEMS = 5
"""Problems named in one error message (a huge bad body is not answered at length)."""
