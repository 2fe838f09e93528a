"""`pointandgo drive`: a control system on a scene, with physics, from JSON lines to JSON lines.

Input, one JSON object a line: ``{"t": 0.0, "axes": [x, y, twist], "buttons": ["mode"]}``,
and ``"present": false`` where nobody was at the stick (a live session's input
stalled: every system holds the tool). The axes and ``present`` hold until the
next line's ``t``; a listed button is down for the tick ``t`` falls in (pressed
once; a line in each of several ticks holds it down). Output: one JSON object
per control tick, with the joystick sample the tick took (``axes``,
``buttons``, ``present``): a trial's log turned back into lines
(server/replay.py ``drive_lines``) drives the same run again.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, Strict, StrictBool, ValidationError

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
    present: StrictBool = True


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
    """The joystick sample for each control tick: axes and presence held, buttons down
    for one tick."""
    upcoming = iter(inputs)
    line = next(upcoming, None)
    axes, present = (0.0, 0.0, 0.0), True
    for tick in range(ticks):
        tick_end = (tick + 1) * control_dt_s
        pressed: set[str] = set()
        # Lines whose time falls in this tick take effect at its start.
        while line is not None and line.t < tick_end - 1e-9:
            axes, present = line.axes, line.present
            pressed.update(line.buttons)
            line = next(upcoming, None)
        yield JoystickSample(x=axes[0], y=axes[1], twist=axes[2], buttons=frozenset(pressed), present=present)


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
