"""`pointandgo drive`: a control system on a scene, with physics, from JSON lines to JSON lines.

Input, one JSON object a line: ``{"t": 0.0, "axes": [x, y, twist], "buttons": ["mode"]}``.
The axes hold until the next line's ``t``; a listed button is pressed once, at
``t`` (down for one tick, then up). Output: one JSON object per control tick.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError

from controllers import JoystickSample
from server.teleop import Teleoperation, Tick
from server.webapp.messages import Axis, Button, describe


class InputLine(BaseModel):
    """One line of joystick input, validated as strictly as the websocket's messages
    (numbers are JSON numbers: no strings, no booleans)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    t: Annotated[float, Strict(), Field(ge=0.0, allow_inf_nan=False)]
    axes: tuple[Axis, Axis, Axis] = (0.0, 0.0, 0.0)
    buttons: tuple[Button, ...] = ()


class InputError(ValueError):
    """Joystick input that cannot be driven; the message names the line."""


def parse_inputs(lines: Iterable[str]) -> list[InputLine]:
    """Validate every line first (a bad line drives nothing), in order of non-decreasing t."""
    parsed: list[InputLine] = []
    for number, text in enumerate(lines, start=1):
        if not text.strip():
            continue
        try:
            line = InputLine.model_validate_json(text)
        except ValidationError as error:
            raise InputError(f"input line {number}: {describe(error, 'line')}") from None
        if parsed and line.t < parsed[-1].t:
            raise InputError(f"input line {number}: t {line.t} is before the previous line's {parsed[-1].t}")
        parsed.append(line)
    return parsed


def joystick_stream(inputs: list[InputLine], control_dt_s: float, ticks: int) -> Iterator[JoystickSample]:
    """The joystick sample for each control tick: axes held, buttons down for one tick."""
    upcoming = iter(inputs)
    line = next(upcoming, None)
    axes = (0.0, 0.0, 0.0)
    for tick in range(ticks):
        tick_end = (tick + 1) * control_dt_s
        pressed: set[str] = set()
        # Lines whose time falls in this tick take effect at its start.
        while line is not None and line.t < tick_end - 1e-9:
            axes = line.axes
            pressed.update(line.buttons)
            line = next(upcoming, None)
        yield JoystickSample(x=axes[0], y=axes[1], twist=axes[2], buttons=frozenset(pressed))


def drive(
    teleop: Teleoperation, inputs: list[InputLine], duration_s: float, seed: int | None, noise: bool
) -> Iterator[Tick]:
    """Reset, then tick through ``duration_s`` of simulated time; yields the start and every tick."""
    yield teleop.reset(seed=seed, noise=noise)
    ticks = math.ceil(duration_s / teleop.control_dt_s - 1e-9)
    for sample in joystick_stream(inputs, teleop.control_dt_s, ticks):
        yield teleop.tick(sample)


def tick_json(tick: Tick) -> str:
    """One output line; vectors as lists, undefined vectors as null."""
    return json.dumps(tick.as_record())
