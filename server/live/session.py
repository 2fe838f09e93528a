"""A live session: a session loop in a process of its own, and the server's handle on it.

Each live session runs its physics, its control system and its viser view
in its own process. In threads of one process, sessions queue for one
interpreter lock: eight cereal sessions there slipped behind real time, and
the 95th percentile from input to view was 72 ms. In processes they run
side by side on the machine's cores, and a session that crashes or hangs
takes no other with it. The server's process keeps the web: HTTP, the
input websockets and the relay to each session's viser server.

The two ends talk over a pipe, in the messages below: input and commands
go to the session; its state comes back STATE_PERIOD_S apart, a reply to
each reset, and an acknowledgement of what it has taken. Input is not
queued: the server merges it into one pending hand-over (PendingInput) and
sends that whenever fewer than SEND_WINDOW messages are on their way (the
session acknowledges them with its state, or sooner in a burst), so a burst
of input costs a few messages, never blocks the server and never fills the
pipe; only the session's own silence (SILENCE_TIMEOUT_S) means it
is not responding. Arrival times are stamped by the server on the machine's
monotonic clock, which both processes share, so the session measures its
input-to-view latency from the moment the newest input arrived.

A study trial's session records its trial (server/live/loop.py) and sends the
log back in batches, every LOG_BATCH_S: `Ticks`, each with the tick-log blob
(study/ticklog.py) and the trial's events in it; it ends the trial itself and
says so (`TrialEnded`) after the last batch. The server's handle gives both
to its `TrialListener` (a Recorder writes them: one process writes the
database). A session process that dies loses at most the batch it was making.
"""

from __future__ import annotations

import contextlib
import inspect
import logging
import multiprocessing
import multiprocessing.forkserver
import os
import queue
import signal
import sys
import threading
import time
import types
from collections.abc import Iterator
from dataclasses import dataclass
from dataclasses import fields as dataclass_fields
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any, Protocol

from controllers import MODES, ControllerError, ControlSettings, JoystickSample
from scenes import SceneError
from scenes.registry import TASKS, make_task
from server.live.client_report import ClientReport
from server.live.errors import (
    SESSION_CRASHED,
    SESSION_HUNG,
    SessionEndedError,
    SessionError,
    SessionRefusedError,
)
from server.live.pending_input import InputHandOver, PendingInput
from server.settings import Settings
from study.ticklog import encode_batch, events_of

if TYPE_CHECKING:
    from server.live.loop import TrialRecording

STATE_PERIOD_S = 0.05
"""A session sends its state to the server this often (the HUD shows it at 10 Hz)."""
START_TIMEOUT_S = 60.0
"""Longest wait for a session to start (the first one starts the fork server,
which imports MuJoCo, pinocchio and viser; later ones take a fraction of a second)."""
REPLY_TIMEOUT_S = 5.0
CLOSE_TIMEOUT_S = 2.0
SILENCE_TIMEOUT_S = 5.0
"""A session that has sent nothing for this long (100 state updates) is not responding."""
SEND_WINDOW = 8
"""Input messages on their way to the session (sent, not yet acknowledged) before
further input waits, merged, for an acknowledgement. The pipe holds about 270."""
ACK_EVERY = SEND_WINDOW // 2
"""The session acknowledges input with each state update, and at once when it has
taken this many since: a page's 60 to 180 messages a second need no message more,
and a burst goes on as fast as the session takes it."""
LOG_BATCH_S = 0.25
"""A study trial's ticks go to the server this often (25 ticks at 100 Hz): within the
issue's bound of one second from a tick to the database, with the Recorder's commit."""

log = logging.getLogger(__name__)

PROCESSES = multiprocessing.get_context("forkserver")
"""Where every session's process (and a replay's, server/playback) is started from."""
# Sessions fork from a server process that has imported the heavy modules once;
# forking the web server itself is unsafe (its threads) and spawning is slow.
# Memory a session shares with it costs once, not per session: viser imports rich
# (for its banner) only as its server starts, which cost each session 6 MB of its
# own (benchmarks/session_memory.py), so rich is imported here too.
FORK_SERVER_PRELOAD = ["server.live.loop", "rich.console", "rich.panel", "rich.table", "rich._emoji_codes"]
PROCESSES.set_forkserver_preload(FORK_SERVER_PRELOAD)


_MAIN_SWAP = threading.Lock()
_NO_MAIN = types.ModuleType("__main__")
"""A main module with neither a name to import nor a file to run."""


@contextlib.contextmanager
def no_main_module() -> Iterator[None]:
    """While a session's process is started, hide the main module from multiprocessing.

    multiprocessing prepares every child to unpickle what the main module defines: it
    runs the main module again in the child (as ``__mp_main__``), after the fork. A
    session needs nothing from it (its function and everything it is given live in
    importable modules), and the main is the command line (`pointandgo serve`, the
    script or ``python -m server.cli``), which imports every command's modules: the
    study's database, SQLAlchemy, alembic, typer (some 320 modules). Each session
    paid for them in its own memory, and with its own garbage collections touching,
    and so copying, the pages it shared with the fork server: 80 MB of its own, not
    25, and 1 s to start, not 0.4 (benchmarks/live_sessions.py, 8 cereal sessions)."""
    with _MAIN_SWAP:
        main = sys.modules["__main__"]
        sys.modules["__main__"] = _NO_MAIN
        try:
            yield
        finally:
            sys.modules["__main__"] = main


def start_fork_server() -> None:
    """Start the process that sessions fork from, without waiting for it: it imports
    MuJoCo, pinocchio and viser (about a second) while the server starts, so the
    first participant's session starts as fast as the others (0.1 to 0.2 s)."""
    multiprocessing.forkserver.ensure_running()


State = dict[str, Any]
"""A session's state: a `pointandgo drive` record plus the loop's health (SessionLoop.state)."""


@dataclass(frozen=True)
class TrialSpec:
    """A study trial run by a session: the Trial row's ``trial_id``, its scene ``seed``,
    whether the start pose has the task's ``noise``, and its ``time_limit_s`` of
    simulated time (None: no limit, a free practice)."""

    trial_id: int
    seed: int
    noise: bool = True
    time_limit_s: float | None = None


# server -> session
@dataclass(frozen=True)
class Input:
    hand_over: InputHandOver


@dataclass(frozen=True)
class Client:
    report: ClientReport
    arrival_s: float


@dataclass(frozen=True)
class Reset:
    number: int  # the reply carries it back
    seed: int | None
    noise: bool


@dataclass(frozen=True)
class Close:
    pass


# session -> server
@dataclass(frozen=True)
class Ready:
    viewer_port: int | None
    state: State


@dataclass(frozen=True)
class Refused:
    """Names the registries do not know."""

    reason: str


@dataclass(frozen=True)
class Failed:
    """Any other reason the session could not start."""

    reason: str


@dataclass(frozen=True)
class Update:
    state: State
    taken: int  # input messages the session has taken from the pipe so far


@dataclass(frozen=True)
class Taken:
    """Input messages the session has taken from the pipe so far (between updates)."""

    inputs: int


@dataclass(frozen=True)
class ResetDone:
    number: int
    state: State


@dataclass(frozen=True)
class Ticks:
    """A batch of a trial's tick log: ``n`` ticks from ``first_tick`` (0-based in the
    trial), simulated ``t_first`` to ``t_last`` [s], encoded in ``blob``
    (study.ticklog.encode_batch), with the trial's ``events`` among them (dicts:
    ``tick``, ``t``, ``kind``, ``detail``). ``seq`` numbers the batches from 0;
    ``first_tick_s`` is when its first tick ran [s, time.monotonic()]."""

    trial_id: int
    seq: int
    first_tick: int
    blob: bytes
    n: int
    t_first: float
    t_last: float
    events: tuple[dict[str, Any], ...]
    first_tick_s: float


@dataclass(frozen=True)
class TrialEnded:
    """The trial is over (after its last Ticks): ``outcome`` "success" or "timeout",
    after ``ticks`` ticks recorded (its start included)."""

    trial_id: int
    outcome: str
    ticks: int


class TrialListener(Protocol):
    """What a study trial's session tells: called in the LiveSession's reader thread, in
    the order sent, so it must not block long (put the batch in a queue)."""

    def on_ticks(self, batch: Ticks) -> None: ...

    def on_trial_end(self, ended: TrialEnded) -> None: ...


def control_settings(control: dict[str, float] | None) -> ControlSettings | None:
    """ControlSettings from a dict of its fields (alpha, speed caps: ``alpha_rad``,
    ``linear_speed_m_s``, ``angular_speed_rad_s``, ...); unknown or invalid fields are
    refused (SessionRefusedError) with the valid ones."""
    if control is None:
        return None
    valid = [field.name for field in dataclass_fields(ControlSettings)]
    unknown = sorted(set(control) - set(valid))
    if unknown:
        raise SessionRefusedError(f"unknown control settings {unknown}; valid: {', '.join(valid)}")
    try:
        return ControlSettings(**control)
    except ControllerError as error:
        raise SessionRefusedError(str(error)) from None


def check_scene_options(scene: str, options: dict[str, Any] | None) -> None:
    """Refuse (SessionRefusedError) options the scene's task does not take or whose
    values it refuses, naming the options it takes (a task is made without its
    scene: a fraction of a millisecond)."""
    task = TASKS.get(scene)
    if task is None or not options:
        return  # an unknown scene is refused by the session, with the valid scenes
    taken = [
        parameter.name
        for parameter in list(inspect.signature(task).parameters.values())
        if parameter.kind in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY)
    ]
    valid = ", ".join(taken) or "none"
    unknown = sorted(set(options) - set(taken))
    if unknown:
        raise SessionRefusedError(f"unknown options {unknown} for scene {scene!r}; valid: {valid}")
    try:
        make_task(scene, **options)
    except SceneError as error:
        raise SessionRefusedError(str(error)) from None
    except (TypeError, ValueError) as error:
        raise SessionRefusedError(
            f"options {options} for scene {scene!r} are not valid ({error}); options: {valid}"
        ) from None


class LiveSession:
    """The server's handle on one live session's process. Thread-safe, and never
    blocks its caller on the session: input is merged while SEND_WINDOW messages
    are on their way, so a session that stalls cannot stall the web server's
    event loop, which sends the input."""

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
        self.last_seen_s = time.monotonic()
        self._end_reason: str | None = None
        self._connection, theirs = PROCESSES.Pipe()
        self._process = PROCESSES.Process(
            target=_session_process,
            args=(theirs, scene, system, settings, seed, modes, scene_options, settings_, trial),
            name=f"session-{token[:8]}",
            daemon=True,
        )
        with no_main_module():
            self._process.start()
        theirs.close()
        try:
            ready = self._await_start()
        except BaseException:
            self._stop_process()
            raise
        self.viewer_port = ready.viewer_port
        """The session's viser server on loopback (None: no view)."""
        self._state = ready.state
        self._heard_at_s = time.monotonic()
        self._send_lock = threading.Lock()
        self._input = PendingInput()
        self._client: Client | None = None
        self._inputs_sent = self._inputs_taken = 0
        self._reset_lock = threading.Lock()
        self._resets_asked = 0
        self._resets: queue.SimpleQueue[ResetDone | None] = queue.SimpleQueue()
        self._reader = threading.Thread(target=self._read, name=f"reader-{token[:8]}", daemon=True)
        self._reader.start()

    @property
    def running(self) -> bool:
        return self._process.is_alive()

    @property
    def responding(self) -> bool:
        """Whether the session has sent anything within SILENCE_TIMEOUT_S (it sends its
        state every STATE_PERIOD_S); a hung session is running but not responding."""
        return time.monotonic() - self._heard_at_s < SILENCE_TIMEOUT_S

    @property
    def ended(self) -> bool:
        """It was closed, or its process has ended or hangs: either way, it is over."""
        return self._end_reason is not None or not (self.running and self.responding)

    @property
    def pid(self) -> int | None:
        """The session's process id (for the operator: a session is one process)."""
        return self._process.pid

    @property
    def exit_code(self) -> int | None:
        """The process's exit code once it has ended (negative: killed by that signal)."""
        return self._process.exitcode

    def touch(self) -> None:
        """Someone is still there (a request or a message came in)."""
        self.last_seen_s = time.monotonic()

    def put_input(self, sample: JoystickSample, arrival_s: float) -> None:
        """A joystick sample that arrived at ``arrival_s`` (time.monotonic()) [s]: merged
        into the pending input, which goes to the session as soon as the pipe has room."""
        with self._send_lock:
            self._input.put(sample, arrival_s)
            self._flush()

    def report_client(self, report: ClientReport, arrival_s: float) -> None:
        """What the page says about itself (the latest report goes, like input)."""
        with self._send_lock:
            self._client = Client(report, arrival_s)
            self._flush()

    def reset(self, seed: int | None = None, noise: bool = True) -> State:
        """A new trial in this session; its state at the start. Blocks until the
        session answers (at most REPLY_TIMEOUT_S). A study trial runs once: its
        session refuses (SessionError)."""
        if self.trial is not None:
            raise SessionError("A study trial runs once: it cannot be restarted.")
        with self._reset_lock:
            self._resets_asked += 1
            number = self._resets_asked
            with self._send_lock:
                self._send(Reset(number, seed, noise))
            deadline = time.monotonic() + REPLY_TIMEOUT_S
            while True:
                try:
                    reply = self._resets.get(timeout=max(0.0, deadline - time.monotonic()))
                except queue.Empty:
                    raise SessionEndedError(SESSION_HUNG) from None
                if reply is None:
                    raise self.ended_error()
                if reply.number == number:  # not the late answer to an earlier one
                    return reply.state

    def state(self) -> State:
        """The latest state the session sent (at most STATE_PERIOD_S old while it runs)."""
        return self._state

    def close(self, reason: str) -> None:
        """Stop the session's process, for ``reason`` (a sentence for the participant,
        given to every later request for it): it has CLOSE_TIMEOUT_S to end by itself,
        unless it has stopped responding."""
        with self._send_lock:
            if self._end_reason is None:
                self._end_reason = reason
            with contextlib.suppress(SessionEndedError):
                self._send(Close())
        self._stop_process(CLOSE_TIMEOUT_S if self.responding else 0.0)
        # The process has ended, so the reader sees the end of the pipe and stops; our
        # end is closed after it (closed under its recv, the connection fails oddly).
        if threading.current_thread() is not self._reader:
            self._reader.join(CLOSE_TIMEOUT_S)
        self._connection.close()

    def _flush(self) -> None:
        """Send the pending input and report while fewer than SEND_WINDOW are on their
        way (call with the send lock held)."""
        while self._inputs_sent - self._inputs_taken < SEND_WINDOW:
            hand_over = self._input.take()
            message: Input | Client
            if hand_over is not None:
                message = Input(hand_over)
            elif self._client is not None:
                message, self._client = self._client, None
            else:
                return
            self._send(message)
            self._inputs_sent += 1

    def _send(self, message: Input | Client | Reset | Close) -> None:
        """Send a message (call with the send lock held). It never blocks for long: at
        most SEND_WINDOW input messages and one reset at a time are in the pipe."""
        try:
            self._connection.send(message)
        except (OSError, ValueError):  # a broken pipe, or our end already closed
            raise self.ended_error() from None

    def _await_start(self) -> Ready:
        if not self._connection.poll(START_TIMEOUT_S):
            raise SessionError(f"the live session did not start within {START_TIMEOUT_S:.0f} s")
        try:
            reply = self._connection.recv()
        except EOFError:
            self._process.join(CLOSE_TIMEOUT_S)
            raise self.ended_error() from None
        match reply:
            case Ready():
                return reply
            case Refused(reason):
                raise SessionRefusedError(reason)
            case Failed(reason):
                raise SessionError(reason)
        raise SessionError(f"the live session sent {reply!r} before it started")

    def _read(self) -> None:
        try:
            while True:
                message = self._connection.recv()
                self._heard_at_s = time.monotonic()
                match message:
                    case Update(state, inputs):
                        self._state = state
                        self._acknowledged(inputs)
                    case Taken(inputs):
                        self._acknowledged(inputs)
                    case ResetDone(_, state):
                        self._state = state
                        self._resets.put(message)
                    case Ticks():
                        self._tell("on_ticks", message)
                    case TrialEnded():
                        self.trial_ended = message
                        self._tell("on_trial_end", message)
        except (EOFError, OSError, SessionEndedError):
            self._resets.put(None)  # a reset waiting for its reply fails now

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
        """The session has taken ``inputs`` input messages so far: send what waits."""
        with self._send_lock:
            self._inputs_taken = inputs
            self._flush()

    def ended_error(self) -> SessionEndedError:
        """The error that says, in words for the participant, how this session ended."""
        if self._end_reason is not None:
            return SessionEndedError(self._end_reason)
        self._process.join(0.1)
        if self._process.is_alive():
            return SessionEndedError(SESSION_HUNG)
        log.warning("live session %s: its process ended, exit code %s", self.token[:8], self.exit_code)
        return SessionEndedError(SESSION_CRASHED)

    def _stop_process(self, wait_s: float = CLOSE_TIMEOUT_S) -> None:
        self._process.join(wait_s)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()


def _session_process(*args: Any) -> None:
    """The session process's main function."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's; it closes its sessions
    # Its standard output would carry only viser's banner at each start and stop (printed
    # whatever `verbose` says); errors still go to standard error.
    with open(os.devnull, "w") as nowhere, contextlib.redirect_stdout(nowhere):
        serve(*args)


def serve(
    connection: Connection,
    scene: str,
    system: str,
    settings: Settings,
    seed: int | None = None,
    modes: tuple[str, ...] = MODES,
    scene_options: dict[str, Any] | None = None,
    control: ControlSettings | None = None,
    trial: TrialSpec | None = None,
) -> None:
    """A session's end of the pipe: run the loop, apply what the server sends, send the
    state back (and a trial's log), until the server closes the session or goes
    away. Exits (SystemExit) if the control loop stops by itself."""
    # Imported here, not at the top: the fork server preloads it for the sessions,
    # and the web server, which imports this module too, needs none of it (trimesh
    # and the viewer cost it some 30 MB).
    from server.live.loop import SessionLoop

    try:
        loop = SessionLoop(
            scene,
            system,
            settings,
            seed=seed,
            modes=modes,
            viewer=settings.viewer,
            scene_options=scene_options,
            control=control,
            trial=trial,
        )
    except (SceneError, ControllerError) as error:
        connection.send(Refused(str(error)))
        return
    except Exception as error:
        connection.send(Failed(f"the live session could not start: {error}"))
        raise
    loop.start()
    try:
        connection.send(Ready(loop.viewer.port if loop.viewer else None, loop.state()))
        next_update = time.monotonic() + STATE_PERIOD_S
        log_ = _TrialLogSender(connection, loop.recording) if loop.recording is not None else None
        taken = acknowledged = 0
        while loop.running:  # if its control thread died, the process ends: the server sees it
            if log_ is not None:
                log_.send_due()
            wake = next_update if log_ is None else min(next_update, log_.next_batch_s)
            timeout = max(0.0, wake - time.monotonic())
            while connection.poll(timeout):  # everything waiting, then at most one acknowledgement
                timeout = 0.0
                match connection.recv():
                    case Input(h):
                        loop.latch.put(h.sample, h.arrival_s, h.pressed, h.changed_s)
                        taken += 1
                    case Client(report, arrival_s):
                        loop.report_client(report, arrival_s)
                        taken += 1
                    case Reset(number, seed_, noise):
                        loop.reset(seed=seed_, noise=noise)
                        connection.send(ResetDone(number, loop.state()))
                    case Close():
                        return
            if time.monotonic() >= next_update:
                connection.send(Update(loop.state(), taken))
                next_update = time.monotonic() + STATE_PERIOD_S
                acknowledged = taken
            elif taken - acknowledged >= ACK_EVERY:
                connection.send(Taken(taken))
                acknowledged = taken
        sys.exit("the session's control loop has stopped (its error is above)")
    except (EOFError, OSError):
        return  # the server has gone
    finally:
        loop.close()


class _TrialLogSender:
    """The session's side of a trial's log: a batch every LOG_BATCH_S, and at the
    trial's end the last batch, then TrialEnded (once)."""

    def __init__(self, connection: Connection, recording: TrialRecording) -> None:
        self.connection, self.recording = connection, recording
        self.next_batch_s = time.monotonic() + LOG_BATCH_S
        self._seq = 0
        self._previous: dict[str, Any] | None = None  # the last record sent
        self._ended = False

    def send_due(self) -> None:
        """Send a batch if one is due, and the end once the trial is over."""
        if self._ended:
            return
        over = self.recording.over  # read before taking: no tick is added after it
        if over or time.monotonic() >= self.next_batch_s:
            self._send_batch(over)
            self.next_batch_s = time.monotonic() + LOG_BATCH_S
        if over:
            spec = self.recording.spec
            self.connection.send(TrialEnded(spec.trial_id, str(self.recording.outcome), self.recording.ticks))
            self._ended = True

    def _send_batch(self, last: bool) -> None:
        records, first_s = self.recording.take()
        if not records:
            return
        timed_out = last and self.recording.outcome == "timeout"
        batch = trial_batch(
            self.recording.spec, self._seq, records, self._previous, timed_out=timed_out, first_tick_s=first_s
        )
        self.connection.send(batch)
        self._seq += 1
        self._previous = records[-1]


def trial_batch(
    spec: TrialSpec,
    seq: int,
    records: list[dict[str, Any]],
    previous: dict[str, Any] | None,
    *,
    timed_out: bool,
    first_tick_s: float,
) -> Ticks:
    """Batch ``seq`` of the trial's log: ``records`` (following ``previous``, the last
    record of the batch before; None for batch 0) with their events (events_of; the
    start in batch 0; the timeout at the last record when ``timed_out``).
    ``first_tick_s`` is when the first of them was recorded (time.monotonic)."""
    events = events_of(records, previous)
    if previous is None:
        detail = {"seed": spec.seed, "noise": spec.noise, "time_limit_s": spec.time_limit_s}
        events.insert(0, {"tick": 0, "t": records[0]["t"], "kind": "start", "detail": detail})
    if timed_out:
        end = records[-1]
        events.append(
            {"tick": end["tick"], "t": end["t"], "kind": "timeout", "detail": {"limit_s": spec.time_limit_s}}
        )
    return Ticks(
        trial_id=spec.trial_id,
        seq=seq,
        first_tick=int(records[0]["tick"]),
        blob=encode_batch(records),
        n=len(records),
        t_first=float(records[0]["t"]),
        t_last=float(records[-1]["t"]),
        events=tuple(events),
        first_tick_s=first_tick_s,
    )
