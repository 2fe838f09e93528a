"""The playhead of a playback: play, pause, seek and speed over a trial's simulated time.

The playhead is a simulated time [s] in the trial (0 … its duration). Playing moves
it at ``speed`` times the wall clock; it never passes what is re-simulated: it waits
at the last tick done (``waiting``) until the run catches up. A seek is taken at
once, also beyond what is done: the view shows the last tick done meanwhile, and
the playhead's tick as soon as it is re-simulated. At the trial's end playing stops.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

MIN_SPEED = 0.25
MAX_SPEED = 4.0
"""The speeds a playback takes: a quarter of real time to four times it."""

SHOWN_CHARS = 40
"""A refused value is quoted up to this many characters."""


class PlaybackInputError(ValueError):
    """A control a playback does not take (a seek outside the trial, a speed out of range)."""


def shown(value: object) -> str:
    """``value`` as a refusal quotes it: as JSON (what the page sent), cut short."""
    try:
        text = json.dumps(value, ensure_ascii=False)
    except (TypeError, ValueError):  # not JSON's (or an integer too long to print)
        text = type(value).__name__
    return text if len(text) <= SHOWN_CHARS else text[: SHOWN_CHARS - 1] + "…"


def _not(got: str | None, field: str) -> str:
    return f", not {got}" if got is not None else f", given as {field}: this one has none"


def seek_refusal(duration_s: float, got: str | None) -> str:
    """A seek refused: ``got`` is what came (:func:`shown`), None if its field is missing."""
    return f"a seek goes to 0 … {duration_s:.2f} s of the trial" + _not(got, "t_s")


def speed_refusal(got: str | None) -> str:
    """A speed refused: ``got`` is what came (:func:`shown`), None if its field is missing."""
    return f"a speed is {MIN_SPEED:g} to {MAX_SPEED:g} times real time" + _not(got, "speed")


@dataclass
class PlayClock:
    """The playhead over a trial of ``ticks`` ticks, ``control_dt_s`` [s] apart. Not
    thread-safe: one thread moves it (:meth:`advance`) and applies the controls."""

    ticks: int
    control_dt_s: float
    t_s: float = 0.0
    """The playhead [s] of simulated time."""
    playing: bool = False
    speed: float = 1.0

    @property
    def duration_s(self) -> float:
        return (self.ticks - 1) * self.control_dt_s

    @property
    def target_tick(self) -> int:
        """The tick at the playhead (the last one at or before it)."""
        return min(self.ticks - 1, math.floor(self.t_s / self.control_dt_s + 1e-9))

    def shown_tick(self, done: int) -> int:
        """The tick to show when ``done`` ticks are re-simulated (at least one is)."""
        return min(self.target_tick, done - 1)

    def play(self) -> None:
        """Play from the playhead; from the start again if it is at the end."""
        if self.target_tick >= self.ticks - 1:
            self.t_s = 0.0
        self.playing = True

    def pause(self) -> None:
        self.playing = False

    def seek(self, t_s: float) -> None:
        """Move the playhead to ``t_s`` [s] (0 … the trial's duration)."""
        if not (math.isfinite(t_s) and 0.0 <= t_s <= self.duration_s + 1e-9):
            raise PlaybackInputError(seek_refusal(self.duration_s, shown(t_s)))
        self.t_s = min(t_s, self.duration_s)

    def set_speed(self, speed: float) -> None:
        if not (math.isfinite(speed) and MIN_SPEED <= speed <= MAX_SPEED):
            raise PlaybackInputError(speed_refusal(shown(speed)))
        self.speed = speed

    def advance(self, wall_dt_s: float, done: int) -> None:
        """``wall_dt_s`` [s] have passed with ``done`` ticks re-simulated: move the playhead
        on if playing, at most to the last tick done; stop at the end."""
        if not self.playing:
            return
        last_done_s = (done - 1) * self.control_dt_s
        if self.t_s < last_done_s:
            self.t_s = min(self.t_s + self.speed * wall_dt_s, last_done_s)
        if self.target_tick >= self.ticks - 1:
            self.t_s = self.duration_s
            self.playing = False

    def waiting(self, done: int) -> bool:
        """Whether the playhead is ahead of what is re-simulated (the view waits)."""
        return self.target_tick > done - 1
