"""A live session: a session loop in a process of its own, and the server's handle on it.

Each live session runs its physics, its control system and its viser view
in its own process. In threads of one process, sessions queue for one
interpreter lock: eight cereal sessions there slipped behind real time, and
the 95th percentile from input to view was 72 ms. In processes they run
side by side on the machine's cores, and a session that crashes or hangs
takes no other with it. The server's process keeps the web: HTTP, the
input websockets and the relay to each session's viser server.

The two ends talk over a pipe (server/simprocess: the process, its handle and
its loop; server/live/messages.py: the session's messages): input and commands
go to the session (server/live/session_process.py); its state comes back
STATE_PERIOD_S apart, a reply to each reset, and an acknowledgement of what it
has taken. Input is not queued: the server merges it (server/live/input_window.py)
and sends it whenever fewer than SEND_WINDOW messages are on their way, so a
burst of input costs a few messages, never blocks the server and never fills
the pipe; only the session's own silence (SILENCE_TIMEOUT_S) means it is not
responding. Arrival times are stamped by the server on the machine's monotonic
clock, which both processes share, so the session measures its input-to-view
latency from the moment the newest input arrived. A study trial's session sends
its log back too (server/live/trial_log.py).
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from typing import Any

from controllers import MODES, JoystickSample
from server.live.client_report import REPORT_INTERVAL_S, ClientReport
from server.live.errors import (
    SESSION_CRASHED,
    SESSION_HUNG,
    SessionEndedError,
    SessionError,
    SessionRefusedError,
)
from server.live.input_window import InputWindow
from server.live.messages import Reset, Shown, Taken, Update, Watched
from server.live.session_options import check_scene_options, control_settings
from server.live.session_process import serve
from server.live.trial_log import Ticks, TrialEnded, TrialListener, TrialSpec
from server.settings import Settings
from server.simprocess.handle import Failures, SimProcess
from server.simprocess.messages import State

SILENCE_TIMEOUT_S = 5.0
"""A session that has sent nothing for this long (100 state updates) is not responding."""

log = logging.getLogger(__name__)


class LiveSession(SimProcess):
    """The server's handle on one live session's process. Thread-safe, and never
    blocks its caller on the session: input is merged while SEND_WINDOW messages
    are on their way, so a session that stalls cannot stall the web server's
    event loop, which sends the input."""

    FAILURES = Failures(
        error=SessionError,
        refused=SessionRefusedError,
        ended=SessionEndedError,
        not_started="the live session did not start within {timeout_s:.0f} s",
        sent_before_start="the live session sent {reply!r} before it started",
        hung=SESSION_HUNG,
        crashed=SESSION_CRASHED,
    )

    def __init__(
        self,
        token: str,
        scene: str,
        system: str,
        settings: Settings,
        seed: int | None = None,
        modes: tuple[str, ...] = MODES,
        scene_options: dict[str, Any] | None = None,
        control: dict[str, float] | None = None,
        trial: TrialSpec | None = None,
        listener: TrialListener | None = None,
    ) -> None:
        """Start the session's process and wait until it runs; raises
        SessionRefusedError for names the registries do not know, and for scene
        options or control settings (ControlSettings fields) that are not valid.
        A ``trial`` (it starts from its own seed and noise) is recorded and its log
        given to ``listener``."""
        check_scene_options(scene, scene_options)
        settings_ = control_settings(control)
        self.token = token
        self.scene_name, self.system_name = scene, system
        self.trial = trial
        """The study trial this session runs (None: a sandbox session)."""
        self.trial_ended: TrialEnded | None = None
        """How the trial ended, once the session has said so."""
        self._listener = listener
        self._window = InputWindow()
        self._views = 0  # relayed to the session's viser server now (watching)
        self._reported_s: float | None = None  # when the last report taken arrived [s, monotonic]
        super().__init__(
            serve,
            (scene, system, settings, seed, modes, scene_options, settings_, trial),
            name=f"session-{token[:8]}",
            label=f"live session {token[:8]}",
            silence_timeout_s=SILENCE_TIMEOUT_S,
        )

    def put_input(self, sample: JoystickSample, arrival_s: float) -> None:
        """A joystick sample that arrived at ``arrival_s`` (time.monotonic()) [s]: merged
        into the pending input, which goes to the session as soon as the pipe has room."""
        with self._send_lock:
            self._window.put(sample, arrival_s)
            self._window.flush(self.send)

    def report_client(self, report: ClientReport, arrival_s: float) -> None:
        """What the page says about itself (the latest report goes, like input); one that
        arrives sooner than REPORT_INTERVAL_S after the last taken is ignored."""
        with self._send_lock:
            if self._reported_s is not None and arrival_s - self._reported_s < REPORT_INTERVAL_S:
                return
            self._reported_s = arrival_s
            self._window.report(report, arrival_s)
            self._window.flush(self.send)

    def view_shown(self, arrival_s: float) -> None:
        """The page's 3D view has drawn (the report arrived at ``arrival_s``,
        time.monotonic() [s]): a study trial's clock starts, if it has not yet (its first
        input would start it too). Nothing changes for a sandbox session."""
        self.send(Shown(arrival_s))

    @contextlib.contextmanager
    def watching(self) -> Iterator[None]:
        """A view of the session (a page's, its second view, a spectator's, a bot's) is
        relayed while the block runs: the session makes display frames only while one
        is (server/live/messages.py ``Watched``). A session that has ended is told nothing."""
        self._tell_views(+1)
        try:
            yield
        finally:
            self._tell_views(-1)

    def _tell_views(self, change: int) -> None:
        with self._send_lock, contextlib.suppress(SessionEndedError):
            self._views += change
            self.send(Watched(self._views))

    def reset(self, seed: int | None = None, noise: bool = True) -> State:
        """A new trial in this session; its state at the start. Blocks until the
        session answers (at most REPLY_TIMEOUT_S). A study trial runs once: its
        session refuses (SessionError)."""
        if self.trial is not None:
            raise SessionError("A study trial runs once: it cannot be restarted.")
        return self.ask(lambda number: Reset(number, seed, noise)).state

    def ended_error(self) -> SessionEndedError:
        """The error that says, in words for the participant, how this session ended."""
        return SessionEndedError(self.ended_reason())

    def _receive(self, message: object) -> None:
        match message:
            case Update(state, inputs):
                self._state = state
                self._acknowledged(inputs)
            case Taken(inputs):
                self._acknowledged(inputs)
            case Ticks():
                self._tell("on_ticks", message)
            case TrialEnded():
                self.trial_ended = message
                self._tell("on_trial_end", message)

    def _tell(self, hook: str, message: Ticks | TrialEnded) -> None:
        """Give the listener a batch or the end; its failure is logged, and the
        session's messages keep being read."""
        if self._listener is None:
            return
        try:
            getattr(self._listener, hook)(message)
        except Exception:
            log.exception("live session %s: the trial listener failed on %s", self.token[:8], message)

    def _acknowledged(self, inputs: int) -> None:
        """The session has taken ``inputs`` input messages so far: send what waits (a
        pipe gone is the reader's to see, at its next message)."""
        with self._send_lock, contextlib.suppress(SessionEndedError):
            self._window.taken(inputs)
            self._window.flush(self.send)
