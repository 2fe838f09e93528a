"""One live trial as a simulated participant does it through the real interface: the
trial started through the participant API, the 3D view's socket read as a browser's
viser client reads it (server/bot/view.py), the HUD read from the input socket, and
input sent on it 60 times a second, as the trial page does (web/static/live.js).

The page's order is kept: the view first; once it has shown the whole arm, a
``view_shown`` message (a study trial's clock starts at it), then input; a
``client`` report about once a second. The trial is over when the input socket closes
with CLOSE_TRIAL_OVER (its end is stored), or, for a tutorial's free practice, when
the participant has tried what they meant to (they then go on to the next step,
which ends it).

What the participant sees: the bodies' poses as the view sends them, a reaction time
late (server/bot/human.py), and the HUD's words (the mode, the gripper, the time).
They never see the server's state otherwise. A participant who does not see the scene
(``pointandgo bot`` without ``--view``) opens no view socket and has only the HUD: the
trial's clock starts at their first input, and they try the stick without aim
(server/bot/wander.py).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import websockets

from controllers import MODES
from controllers.policies import TASK_POLICIES
from server.bot.client import Api, RefusedError, UnreachableError
from server.bot.driver import Driver, tool_of
from server.bot.hands import NEUTRAL, Stick, hands_for
from server.bot.human import Hand, Person
from server.bot.mirror import Mirror
from server.bot.view import SUBPROTOCOL, View, ViewFormatError
from server.bot.wander import Wander

SEND_HZ = 60.0
"""Input messages a second, as the trial page sends them."""
REPORT_S = 1.0
CLOSE_TRIAL_OVER = 4000
"""The input socket's close code once the trial's end is stored (input_socket.py)."""
CLOSE_SESSION_ENDED = 4410
"""... and once its session ended before the trial did (the trial runs again)."""
INTERRUPTED = "interrupted"
CONNECTION_LOST = frozenset({1001, 1006, 1011, 1012, 1013, 1014})
"""Close codes of a connection lost with the server, not of a trial's end: going away, none
(dropped), an error, a restart, try again later, a bad gateway (the proxy's instance gone)."""
LOST = "lost"
CUT_OFF_WAIT_S = 120.0
"""How long a participant whose connection dropped waits to learn, from the participant API
as the page polls it, that the run was cut off [s]: an instance gone is judged so after
its heartbeat's expiry (10 s) and a whole expiry of another's own heartbeats, a page away
after the reconnect grace (15 s)."""
CUT_OFF_POLL_S = 1.0
"""How often it asks (web/static/participant.js, TRIAL_POLL_MS)."""
CLOSE_WORDS = {"Task done": "success", "Time is up": "timeout", "practice has ended": "abandoned"}
"""How the page tells a trial's end, when the socket closes before a last HUD state says
it (server/trials/runner.py TRIAL_CLOSINGS: the sentences the participant reads)."""
VIEW_WAIT_S = 60.0
"""The longest a participant waits for the view to show the arm [s]."""
KEEP_SEEN_S = 2.0
"""What the view showed is kept this long [s] (the reaction time looks back less far)."""
VIEW_GONE_S = 3.0
SLOW_HOLD = 4.0
"""A hold of the stick measured on the trial's clock lasts at most this many times as
long by the wall clock (a clock that does not run, or runs very slowly): a server at a
quarter of real time is far past any the benchmarks call held."""
PROBE_S = 1.2
"""How long each probe of a free practice holds the stick [s]."""
SWEEP_RAD = 0.25
"""A probe's tilt to the side that turns the tool this much or more about the vertical is
Point and Go's sweep; Cartesian translation does not turn it."""
UNSEEN = "unseen"
"""What a participant who sees only the HUD takes a system with modes to be: its modes'
names tell SCL (none) from the others, nothing tells those apart."""


@dataclass
class TrialOutcome:
    """How a trial went, as the participant saw it."""

    step: str
    trial: int
    outcome: str
    """The close reason's word ("success", "timeout", ...), or "tried" for a free practice."""
    seconds: float
    """Wall time from the start request to the end [s]."""
    switches: int
    frames: int
    view_bytes: int
    view_fps: float | None
    """Frames a second the view sent, from its first frame to its last (None: no view)."""
    sent: int
    system: str | None = None
    """What the participant took the system to be, after a free practice's probes."""
    hud: dict[str, Any] = field(default_factory=dict)


class LiveTrial:
    """One trial's sockets and the participant driving it."""

    def __init__(
        self,
        api: Api,
        step: dict[str, Any],
        person: Person,
        rng: np.random.Generator,
        *,
        sees_scene: bool = True,
    ) -> None:
        self.api, self.step, self.person, self.rng = api, step, person, rng
        self.sees_scene = sees_scene
        """Whether the participant has the 3D view (else the HUD only)."""
        self.view = View()
        self.hud: dict[str, Any] = {}
        self.mirror = Mirror(str(step["task"]))
        self._seen: deque[tuple[float, View]] = deque()
        """What the view showed: when, each node's position and orientation."""
        self._closed: tuple[int, str] | None = None
        self._failure: RefusedError | None = None
        """What a socket's reader met that the participant cannot go on with."""
        self._view_closed_at: float | None = None
        self._frames_at: tuple[float, float] | None = None
        """When the view's first and latest frames came [s, monotonic]."""
        self.sent = 0

    async def run(self, system: str | None, dead_zone: float, free: bool) -> TrialOutcome:
        """Start (or join) the step's trial and drive it to its end. ``system``: what the
        participant takes the system to be (None: find out, in a free practice)."""
        started_at = time.monotonic()
        started = await self.api.start_trial()
        try:
            result = await self._run(started, system, dead_zone, free)
        except (OSError, websockets.InvalidHandshake) as error:
            raise UnreachableError(f"the trial's sockets cannot be opened: {error}") from None
        outcome, switches, found = result
        if outcome == LOST:
            outcome = await self._until_cut_off(int(started["trial"]))
        return TrialOutcome(
            step=str(started["step"]),
            trial=int(started["trial"]),
            outcome=outcome,
            seconds=time.monotonic() - started_at,
            switches=switches,
            frames=self.view.frames,
            view_bytes=self.view.received_bytes,
            view_fps=self._view_fps(),
            sent=self.sent,
            system=found,
            hud={key: self.hud.get(key) for key in ("t", "mode_switches", "outcome", "success")},
        )

    async def _until_cut_off(self, trial_id: int) -> str:
        """After the connection dropped: wait, as the page does, until the participant API
        no longer has the trial running (it was cut off: it runs again), then INTERRUPTED.
        An API that cannot be reached stops the participant (UnreachableError)."""
        deadline = time.monotonic() + CUT_OFF_WAIT_S
        while time.monotonic() < deadline:
            running = await self.api.trial()
            if running is None or running.get("trial") != trial_id:
                return INTERRUPTED
            await asyncio.sleep(CUT_OFF_POLL_S)
        raise RefusedError(
            f"the connection to trial {trial_id} dropped, and it ran on for {CUT_OFF_WAIT_S:g} s"
        )

    def _view_fps(self) -> float | None:
        if self._frames_at is None or self.view.frames < 2:
            return None
        first, last = self._frames_at
        return (self.view.frames - 1) / (last - first) if last > first else None

    async def _run(
        self, started: dict[str, Any], system: str | None, dead_zone: float, free: bool
    ) -> tuple[str, int, str | None]:
        base = self.api.websocket_url
        if not self.sees_scene:
            async with websockets.connect(base + started["input_url"], max_size=2**20) as socket:
                reader = asyncio.create_task(self._read_hud(socket))
                try:
                    return await self._wander(socket, dead_zone, free)
                finally:
                    reader.cancel()
                    with contextlib.suppress(asyncio.CancelledError, websockets.ConnectionClosed):
                        await reader
        viewer = started["viewer_url"].rstrip("/")
        async with (
            websockets.connect(base + started["input_url"], max_size=2**20) as socket,
            websockets.connect(
                base + viewer, subprotocols=[websockets.Subprotocol(SUBPROTOCOL)], max_size=None
            ) as view_socket,
        ):
            readers = [
                asyncio.create_task(self._read_view(view_socket)),
                asyncio.create_task(self._read_hud(socket)),
            ]
            try:
                return await self._drive(socket, system, dead_zone, free)
            finally:
                for reader in readers:
                    reader.cancel()
                for reader in readers:
                    with contextlib.suppress(asyncio.CancelledError, websockets.ConnectionClosed):
                        await reader

    # ---- reading ----

    async def _read_view(self, socket: websockets.ClientConnection) -> None:
        try:
            async for raw in socket:
                if isinstance(raw, str):
                    continue
                self.view.take(raw)
                now = time.monotonic()
                self._frames_at = (now if self._frames_at is None else self._frames_at[0], now)
                self._seen.append((now, self.view.seen()))
                while len(self._seen) > 1 and self._seen[1][0] < now - KEEP_SEEN_S:
                    self._seen.popleft()
        except ViewFormatError as error:
            self._failure = RefusedError(f"the 3D view sent what a viser client cannot read: {error}")
        except websockets.ConnectionClosed:
            pass
        self._view_closed_at = time.monotonic()

    async def _read_hud(self, socket: websockets.ClientConnection) -> None:
        try:
            async for text in socket:
                message = json.loads(text)
                if not isinstance(message, dict):
                    raise ValueError("not a JSON object")
                if message.get("type") == "hud":
                    self.hud = message
                elif message.get("type") == "error":
                    detail = message.get("detail")
                    self._failure = RefusedError(f"the input socket refused a message: {detail}")
                    return
        except websockets.ConnectionClosed:
            pass
        except ValueError as error:  # json's errors are ValueErrors too
            self._failure = RefusedError(f"the input socket sent what the page cannot read: {error}")
            return
        close = socket.close_code
        self._closed = (close if close is not None else 1006, socket.close_reason or "")

    def _look(self) -> bool:
        """Set the mirror to what was seen a reaction time ago; False before anything was."""
        cutoff = time.monotonic() - self.person.reaction_s
        latest = None
        while self._seen and self._seen[0][0] <= cutoff:
            latest = self._seen.popleft()
        if latest is not None:
            self._seen.appendleft(latest)  # the newest one old enough stays for the next look
        elif not self._seen:
            return False
        else:
            latest = self._seen[0]
        self.mirror.follow(latest[1], float(self.hud.get("t") or 0.0))
        return self.mirror.complete

    # ---- driving ----

    async def _drive(
        self, socket: websockets.ClientConnection, system: str | None, dead_zone: float, free: bool
    ) -> tuple[str, int, str | None]:
        shown = await self._until(lambda: self._look() and bool(self.hud), "the 3D view did not show the arm")
        if shown is not None:  # the trial ended first
            return shown
        with contextlib.suppress(websockets.ConnectionClosed):  # closed: the loop below sees why
            await socket.send(json.dumps({"type": "view_shown"}))
        modes = tuple(self.step.get("modes") or ("scl",))
        hand = Hand(self.person, self.rng, dead_zone)
        if free:
            found = await self._probe(socket, modes, hand)
            return "tried", 0, found
        assert system is not None
        task = str(self.step["task"])
        if task not in TASK_POLICIES:
            raise RefusedError(f"no policy drives the task {task!r}")
        driver = Driver(TASK_POLICIES[task](), hands_for(system, modes, task), self.person, hand)
        observation = self.mirror.observation()
        mode = self.hud.get("mode") or modes[0]
        driver.start(
            observation, tool_of(observation), str(mode), float(self.hud.get("gripper_command") or 0)
        )
        last_report = 0.0
        while self._closed is None:
            self._check()
            tick_start = time.monotonic()
            self._look()
            observation = self.mirror.observation()
            tool = tool_of(observation)
            driver.seen_mode(self.hud.get("mode"), observation.t_s, tool)
            stick, buttons = driver.act(observation, tool)
            last_report = await self._sample(socket, stick, buttons, tick_start, last_report)
        outcome, _, _ = self._ended()
        return outcome, driver.switches, None

    async def _wander(
        self, socket: websockets.ClientConnection, dead_zone: float, free: bool
    ) -> tuple[str, int, str | None]:
        """Drive with the HUD only (:attr:`sees_scene` False): a free practice tells SCL
        (no mode named) from a system with modes, and a trial is the stick tried without
        aim (server/bot/wander.py) until it ends."""
        shown = await self._until(lambda: bool(self.hud), "the page's HUD did not come")
        if shown is not None:  # the trial ended first
            return shown
        hand = Hand(self.person, self.rng, dead_zone)
        wander = Wander(self.rng, hand)
        started = time.monotonic()
        last_report = 0.0
        while self._closed is None:
            self._check()
            tick_start = time.monotonic()
            if free and tick_start - started >= 2 * PROBE_S:
                return "tried", 0, ("scl" if self.hud.get("mode") is None else UNSEEN)
            closed = bool(self.hud.get("gripper_command"))
            stick, buttons = wander.act(tick_start - started, 1.0 / SEND_HZ, closed)
            if free:  # a practice of what the stick does, not of the buttons
                buttons = ()
            last_report = await self._sample(socket, stick, buttons, tick_start, last_report)
        outcome, _, _ = self._ended()
        return outcome, (0 if free else int(self.hud.get("mode_switches") or 0)), None

    async def _sample(
        self,
        socket: websockets.ClientConnection,
        stick: Stick,
        buttons: tuple[str, ...],
        began_s: float,
        reported_s: float,
    ) -> float:
        """One input sample as the page sends it: the stick and buttons, a client report
        when a second has passed since ``reported_s``, then the rest of the 60 Hz period
        begun at ``began_s`` [s, monotonic]. When the report was last sent."""
        await self._send(socket, stick, buttons)
        if began_s - reported_s >= REPORT_S:
            await self._report(socket)
            reported_s = began_s
        await asyncio.sleep(max(0.0, 1.0 / SEND_HZ - (time.monotonic() - began_s)))
        return reported_s

    async def _until(self, ready: Callable[[], bool], late: str) -> tuple[str, int, str | None] | None:
        """Wait until ``ready()`` (None), or the trial's end if it comes first; a
        participant who has waited VIEW_WAIT_S gives up (RefusedError: ``late``)."""
        deadline = time.monotonic() + VIEW_WAIT_S
        while not ready():
            self._check()
            if self._closed is not None:
                return self._ended()
            if time.monotonic() > deadline:
                raise RefusedError(f"{late} within a minute")
            await asyncio.sleep(0.05)
        return None

    def _check(self) -> None:
        """Stop on what a reader met; and on a view gone while the trial goes on (its
        socket closes with the input socket's at the trial's end, within a moment)."""
        if self._failure is not None:
            raise self._failure
        gone = self._view_closed_at
        if gone is not None and self._closed is None and time.monotonic() - gone > VIEW_GONE_S:
            raise RefusedError("the 3D view's socket closed while the trial went on")

    def _ended(self) -> tuple[str, int, str | None]:
        assert self._closed is not None
        code, reason = self._closed
        if code == CLOSE_TRIAL_OVER:  # the HUD's last state, or the sentence the page shows
            said = next((outcome for words, outcome in CLOSE_WORDS.items() if words in reason), None)
            return str(self.hud.get("outcome") or said or "over"), 0, None
        if code == CLOSE_SESSION_ENDED:  # stopped before its end: it runs again
            return INTERRUPTED, 0, None
        if code in CONNECTION_LOST:  # its server gone: the API says what became of the trial
            return LOST, 0, None
        raise RefusedError(f"the trial's socket closed with {code}: {reason}")

    async def _send(
        self, socket: websockets.ClientConnection, stick: Stick, buttons: tuple[str, ...]
    ) -> None:
        message = {"type": "input", "axes": [float(v) for v in stick], "buttons": list(buttons)}
        try:
            await socket.send(json.dumps(message))
        except websockets.ConnectionClosed:
            return
        self.sent += 1

    async def _report(self, socket: websockets.ClientConnection) -> None:
        with contextlib.suppress(websockets.ConnectionClosed):
            await socket.send(json.dumps({"type": "client", "send_hz": SEND_HZ, "view_reduced": False}))

    async def _hold(
        self,
        socket: websockets.ClientConnection,
        stick: Stick,
        seconds: float,
        hand: Hand,
        each: Callable[[], None] | None = None,
    ) -> None:
        """Hold ``stick`` for ``seconds`` of the trial's clock, as the HUD tells it: on a
        server that runs slower than real time, the arm then moves as far as it would
        at real time (and at most SLOW_HOLD times as long by the wall clock); ``each``
        is called at every send (a look at the view)."""
        began_t, end = self._hud_t(), time.monotonic() + SLOW_HOLD * seconds
        while time.monotonic() < end and self._closed is None and self._hud_t() - began_t < seconds:
            await self._send(socket, hand.hold(stick, 1.0 / SEND_HZ), ())
            if each is not None:
                each()
            await asyncio.sleep(1.0 / SEND_HZ)

    def _hud_t(self) -> float:
        """The trial's clock, as the HUD last said it [s]."""
        return float(self.hud.get("t") or 0.0)

    async def _probe(
        self, socket: websockets.ClientConnection, modes: tuple[str, ...], hand: Hand
    ) -> str | None:
        """A free practice: find out what the stick does (None: the trial ended first).
        No mode named on the HUD: SCL. Else, in translation, a tilt to the side: a turn
        about the vertical is Point and Go's sweep; then, in rotation, a forward tilt let
        go: the tool going back is Point and Go's position control, staying is the
        velocity ablation's. A study of rotation alone (its ablation) has no translation
        to tell the systems by: the stick is tried, and the system left unknown."""
        if self.hud.get("mode") is None:  # no mode named: one map, no switching
            await self._hold(socket, (0.0, 0.6, 0.0), PROBE_S, hand)
            return None if self._closed else "scl"
        if "translation" not in modes:  # a study of rotation alone: tried, not told apart
            await self._hold(socket, (0.0, 0.6, 0.0), PROBE_S, hand)
            await self._hold(socket, NEUTRAL, 0.6, hand)
            return None if self._closed else UNSEEN
        if not await self._into(socket, "translation", hand):
            return None
        before = self._yaw()
        await self._hold(socket, (0.6, 0.0, 0.0), PROBE_S, hand)
        await self._hold(socket, NEUTRAL, 0.6, hand)
        turned = abs(_wrapped(self._yaw() - before))
        if self._closed:
            return None
        if turned < SWEEP_RAD:
            return "cartesian"
        if "rotation" not in modes:
            return "png"
        if not await self._into(socket, "rotation", hand):
            return None
        home = self._pointing()
        seen = [0.0]  # the largest turn from home seen: the view lags a loaded server's arm

        def look() -> None:
            seen.append(_angle(home, self._pointing()))

        await self._hold(socket, (0.0, 0.8, 0.0), PROBE_S, hand, look)
        await self._hold(socket, NEUTRAL, PROBE_S, hand, look)
        await self._hold(socket, NEUTRAL, PROBE_S, hand)
        back = self._pointing()
        if self._closed:
            return None
        gone, left = max(seen), _angle(home, back)
        if gone < SWEEP_RAD:
            raise RefusedError(
                f"a forward tilt in rotation mode turned the tool {math.degrees(gone):.0f} degrees"
            )
        return "png" if left < gone / 2 else "png-vel"

    async def _into(self, socket: websockets.ClientConnection, mode: str, hand: Hand) -> bool:
        """Press the mode button until the page names ``mode`` (False: the trial ended)."""
        for _ in range(len(MODES) + 1):
            if self._closed:
                return False
            if self.hud.get("mode") == mode:
                return True
            await self._send(socket, NEUTRAL, ("mode",))
            await self._hold(socket, NEUTRAL, 0.5 + self.person.reaction_s, hand)
        if self._closed:
            return False
        raise RefusedError(
            f"the mode button did not bring {mode} mode (the page names {self.hud.get('mode')})"
        )

    def _yaw(self) -> float:
        """The heading of whichever tool axis, z1 or x1, lies flatter [rad]."""
        self._look()
        rot = self.mirror.observation().pinch.rot
        axis = max((rot[:, 2], rot[:, 0]), key=lambda a: float(np.hypot(a[0], a[1])))
        return math.atan2(float(axis[1]), float(axis[0]))

    def _pointing(self) -> np.ndarray:
        self._look()
        return np.array(self.mirror.observation().pinch.rot[:, 2])


def _wrapped(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arccos(np.clip(a @ b, -1.0, 1.0)))
