"""The latest joystick input of a live session, as the control loop should see it.

Input messages arrive whenever the browser sends them (about 60 Hz); the
control loop ticks at its own rate (100 Hz). The latch hands each tick the
last axes and the buttons held, plus any press that came and went between two
ticks (a press is never lost), and says that nobody is at the stick when no
input has arrived for the timeout (``present`` False: the control system
holds the tool where it is, if the browser or its network stalls).

A control system counts a press where a button appears in a tick's sample
(controllers/system.py), and a trial's log stores the buttons held at each
tick, so a press is a tick without the button followed by a tick with it. A
button that was held at the last tick, then released and pressed again before
this one, is therefore given as released for this tick and pressed at the
next: handed over as held, the press would be no press at all.
"""

from __future__ import annotations

import threading

from controllers import JoystickSample


class InputLatch:
    """Thread-safe: the websocket handler calls :meth:`put`, the control loop :meth:`take`."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self._lock = threading.Lock()
        self._latest = JoystickSample()
        self._pressed: set[str] = set()
        self._given: frozenset[str] = frozenset()  # the buttons held in the last sample taken
        self._received_at: float | None = None
        self._changed_at: float | None = None

    def put(
        self,
        sample: JoystickSample,
        now_s: float,
        pressed: frozenset[str] = frozenset(),
        changed_s: float | None = None,
    ) -> None:
        """A new input sample, received at ``now_s`` (monotonic clock) [s]. Input merged
        on the way (server/live/pending_input.py) adds the buttons ``pressed`` since the last
        put, released or not, and when ``sample`` first arrived (``changed_s``)."""
        with self._lock:
            self._pressed |= pressed | (sample.buttons - self._latest.buttons)
            if sample != self._latest:
                self._changed_at = now_s if changed_s is None else changed_s
            self._latest = sample
            self._received_at = now_s

    @property
    def changed_at(self) -> float | None:
        """When the input last changed [s, monotonic]: the start of its latency to the view."""
        return self._changed_at

    def take(self, now_s: float) -> JoystickSample:
        """The sample for the tick at ``now_s``. If input went quiet, the sample is
        absent (no axes, ``present`` False) but the buttons stay as they were: a
        button still held when input comes back is not pressed again. A button
        released and pressed again since the last tick, which had it held, is
        released in this sample and pressed in the next."""
        with self._lock:
            pressed, self._pressed = self._pressed, set()
            # pressed again since the last tick, which had them held: released in this tick
            again = pressed & self._given
            if again:
                self._pressed = again  # and pressed in the next
            latest = self._latest
            buttons = (latest.buttons | pressed) - again
            self._given = buttons
            if self.stale(now_s):
                return JoystickSample(buttons=buttons, present=False)
            if buttons == latest.buttons:
                return latest
            return JoystickSample(latest.x, latest.y, latest.twist, buttons)

    def stale(self, now_s: float) -> bool:
        """Whether no input arrived within the timeout (or none ever did)."""
        return self._received_at is None or now_s - self._received_at > self.timeout_s
