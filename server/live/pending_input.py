"""The input of a live session that the web server has not yet handed to the session.

The browser sends the stick's state about 60 times a second, and more in a
burst (a page that stalled and flushes, or a fast client). Only the latest
state matters to the control loop, so the web server does not queue
messages: it keeps one pending hand-over, into which each message is merged
(the latest axes and held buttons, plus every button pressed since the last
hand-over, even one released since), and hands it to the session's process
when the pipe has room. A burst then costs the pipe one message, and can
neither fill it nor look like a session that has stopped taking input.
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers import JoystickSample


@dataclass(frozen=True)
class InputHandOver:
    """What the session's input latch is given: the latest ``sample``, the buttons
    ``pressed`` since the previous hand-over (a press and release in between is
    still a press), and when the newest message arrived and when the latest
    sample first did [s, time.monotonic(), on the web server]."""

    sample: JoystickSample
    pressed: frozenset[str]
    arrival_s: float
    changed_s: float


class PendingInput:
    """Messages merged until they are handed over. Not thread-safe: its owner locks."""

    def __init__(self) -> None:
        self._latest = JoystickSample()  # the last message, handed over or not
        self._pending: InputHandOver | None = None

    def put(self, sample: JoystickSample, arrival_s: float) -> None:
        """Merge a message that arrived at ``arrival_s`` [s]."""
        pending = self._pending
        pressed = sample.buttons - self._latest.buttons
        changed_s = arrival_s
        if pending is not None:
            pressed |= pending.pressed
            if sample == pending.sample:
                changed_s = pending.changed_s
        self._pending = InputHandOver(sample, frozenset(pressed), arrival_s, changed_s)
        self._latest = sample

    def take(self) -> InputHandOver | None:
        """Everything merged since the last take (None: nothing new)."""
        pending, self._pending = self._pending, None
        return pending
