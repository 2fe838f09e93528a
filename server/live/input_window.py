"""The input a live session's handle has for its process, and what of it is on its way.

Input is not queued: it is merged into one pending hand-over (PendingInput), and the
page's latest report replaces the one before. Both go to the session while fewer than
SEND_WINDOW input messages are unacknowledged; the session acknowledges what it has
taken (server/live/messages.py), and what waited goes then."""

from __future__ import annotations

from collections.abc import Callable

from controllers import JoystickSample
from server.live.client_report import ClientReport
from server.live.messages import SEND_WINDOW, Client, Input
from server.live.pending_input import PendingInput


class InputWindow:
    """What waits to go to the session, and the count of input messages on their way.
    Not thread-safe: its handle calls it with its send lock held."""

    def __init__(self) -> None:
        self._input = PendingInput()
        self._client: Client | None = None
        self._sent = self._taken = 0

    def put(self, sample: JoystickSample, arrival_s: float) -> None:
        """A joystick sample that arrived at ``arrival_s`` (time.monotonic()) [s], merged."""
        self._input.put(sample, arrival_s)

    def report(self, report: ClientReport, arrival_s: float) -> None:
        """The page's latest report (it replaces one not yet sent)."""
        self._client = Client(report, arrival_s)

    def taken(self, inputs: int) -> None:
        """The session has taken ``inputs`` input messages so far."""
        self._taken = inputs

    def flush(self, send: Callable[[Input | Client], None]) -> None:
        """Send the pending input, then the report, while fewer than SEND_WINDOW are on
        their way (a message whose send fails is not counted)."""
        while self._sent - self._taken < SEND_WINDOW:
            hand_over = self._input.take()
            message: Input | Client
            if hand_over is not None:
                message = Input(hand_over)
            elif self._client is not None:
                message, self._client = self._client, None
            else:
                return
            send(message)
            self._sent += 1
