"""A study trial's log on its session's pipe: the trial, its batches of ticks and its end.

A study trial's session records its trial (server/live/loop.py) and sends the log back
in batches, every LOG_BATCH_S: `Ticks`, each with the tick-log blob (study/ticklog.py)
and the trial's events in it; it ends the trial itself and says so (`TrialEnded`)
after the last batch. The server's handle gives both to its `TrialListener` (a
Recorder writes them: one process writes the database). A session process that dies
loses at most the batch it was making.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from study.ticklog import encode_batch, events_of

if TYPE_CHECKING:
    from server.live.loop import TrialRecording

LOG_BATCH_S = 0.25
"""A study trial's ticks go to the server this often (25 ticks at 100 Hz): within the
issue's bound of one second from a tick to the database, with the Recorder's commit."""


@dataclass(frozen=True)
class TrialSpec:
    """A study trial run by a session: the Trial row's ``trial_id``, its scene ``seed``,
    whether the start pose has the task's ``noise``, its ``time_limit_s`` of
    simulated time (None: no limit, a free practice), and whether its view draws the
    control system's ``guides`` (Point and Go's arrows: a study trial's does not, so
    that every system's view is the same; study.participants.trials.GUIDES_SETTING)."""

    trial_id: int
    seed: int
    noise: bool = True
    time_limit_s: float | None = None
    guides: bool = False


# session -> server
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


class TrialLogSender:
    """The session's side of a trial's log: a batch every LOG_BATCH_S, and at the
    trial's end the last batch, then TrialEnded (once)."""

    def __init__(self, recording: TrialRecording) -> None:
        self.recording = recording
        self.next_batch_s = time.monotonic() + LOG_BATCH_S
        self._seq = 0
        self._previous: dict[str, Any] | None = None  # the last record sent
        self._shown_sent = False  # the view_shown event has gone
        self._ended = False

    def due(self) -> list[Ticks | TrialEnded]:
        """A batch if one is due, and the end once the trial is over: to send in order."""
        if self._ended:
            return []
        due: list[Ticks | TrialEnded] = []
        over = self.recording.over  # read before taking: no tick is added after it
        if over or time.monotonic() >= self.next_batch_s:
            due += self._batch(over)
            self.next_batch_s = time.monotonic() + LOG_BATCH_S
        if over:
            spec = self.recording.spec
            due.append(TrialEnded(spec.trial_id, str(self.recording.outcome), self.recording.ticks))
            self._ended = True
        return due

    def _batch(self, last: bool) -> list[Ticks]:
        records, first_s = self.recording.take()
        if not records:
            return []
        timed_out = last and self.recording.outcome == "timeout"
        shown = None if self._shown_sent else self.recording.shown
        batch = trial_batch(
            self.recording.spec,
            self._seq,
            records,
            self._previous,
            timed_out=timed_out,
            first_tick_s=first_s,
            noted=self.recording.take_notes(),
            shown=shown,
        )
        self._shown_sent = self._shown_sent or shown is not None
        self._seq += 1
        self._previous = records[-1]
        return [batch]


def trial_batch(
    spec: TrialSpec,
    seq: int,
    records: list[dict[str, Any]],
    previous: dict[str, Any] | None,
    *,
    timed_out: bool,
    first_tick_s: float,
    noted: Sequence[dict[str, Any]] = (),
    shown: dict[str, Any] | None = None,
) -> Ticks:
    """Batch ``seq`` of the trial's log: ``records`` (following ``previous``, the last
    record of the batch before; None for batch 0) with their events (events_of; the
    start in batch 0; ``view_shown`` at tick 0 in the first batch after the clock
    started, ``shown`` its detail; the events ``noted`` since the batch before (the
    page's ``view`` layouts), in tick order; the timeout at the last record when
    ``timed_out``).
    ``first_tick_s`` is when the first of them was recorded (time.monotonic)."""
    events = events_of(records, previous)
    if shown is not None:  # tick 0 may have gone in an earlier batch: the trial waited for its view
        events.insert(0, {"tick": 0, "t": 0.0, "kind": "view_shown", "detail": shown})
    if previous is None:
        detail = {"seed": spec.seed, "noise": spec.noise, "time_limit_s": spec.time_limit_s}
        events.insert(0, {"tick": 0, "t": records[0]["t"], "kind": "start", "detail": detail})
    events = sorted([*events, *noted], key=lambda event: int(event["tick"]))  # stable: the start first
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
