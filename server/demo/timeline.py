"""When a simulated participant moves the stick, rests, switches modes and presses the
gripper's buttons: a trial's ticks laid out as input segments and neutral intervals.

The layout is made so that the trial's metrics (study.metrics) come out as asked:
every *pause* is a neutral stick of at least :data:`PAUSE_TICKS` ticks between two
input segments, every *gap* a neutral stick too short to be one, a mode switch is a
press of the mode button in a pause (the mode changes on the tick it is pressed), the
neutral start (before the first input) and end (after the last) are no pauses.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from server.teleop import CONTROL_DT_S

PAUSE_TICKS = 12
"""The shortest pause [ticks]: 0.12 s at 100 Hz, above the paper's 0.1 s threshold
with a margin for the metrics' rounding of t."""
GAP_TICKS = (2, 7)
"""A neutral moment too short to count as a pause [ticks]: 0.02-0.07 s."""
GAPS_PER_PAUSE = 0.3
"""Short gaps per pause (an estimate: a hand rarely holds a stick exactly off-centre)."""
PAUSE_MEAN_TICKS = 45
"""Mean length of a pause beyond PAUSE_TICKS [ticks] (exponential): pauses of 0.12-3 s."""
PAUSE_MAX_TICKS = 300
MIN_SEGMENT_TICKS = 8
"""The shortest input segment [ticks]."""
PRESS_TICKS = 3
"""A button held this many ticks (a press is the tick where it appears)."""
REACTION_S = (0.5, 1.5)
"""The neutral stick at a trial's start, before the first input [s]."""


@dataclass
class Segment:
    """Input ticks ``start`` to ``stop - 1`` in ``mode``."""

    start: int
    stop: int
    mode: str


@dataclass
class Interval:
    """Neutral ticks ``start`` to ``stop - 1`` after an input segment; ``pause`` or a gap."""

    start: int
    stop: int
    pause: bool


@dataclass
class Timeline:
    """A trial of ``n`` ticks (tick 0 its start): its input segments, the neutral
    intervals between them (``intervals[i]`` follows ``segments[i]``), the mode of every
    tick and the buttons pressed (tick -> names)."""

    n: int
    segments: list[Segment]
    intervals: list[Interval]
    modes: list[str]
    buttons: dict[int, list[str]] = field(default_factory=dict)

    @property
    def pauses(self) -> int:
        return sum(interval.pause for interval in self.intervals)

    @property
    def mode_switches(self) -> int:
        return sum(a != b for a, b in zip(self.modes, self.modes[1:], strict=False))

    def press(self, tick: int, button: str) -> None:
        """Hold ``button`` from ``tick`` for PRESS_TICKS ticks (within the trial)."""
        for held in range(tick, min(tick + PRESS_TICKS, self.n)):
            self.buttons.setdefault(held, []).append(button)

    def envelope(self) -> np.ndarray:
        """(n,) how far the stick is deflected, 0 at rest, 0.2-1 within a segment (a
        smooth rise and fall)."""
        out = np.zeros(self.n)
        for segment in self.segments:
            length = segment.stop - segment.start
            u = (np.arange(length) + 0.5) / length
            out[segment.start : segment.stop] = 0.2 + 0.8 * np.sin(np.pi * u)
        return out

    def in_mode(self, mode: str) -> np.ndarray:
        """(n,) bool: input ticks in ``mode``."""
        out = np.zeros(self.n, dtype=bool)
        for segment in self.segments:
            if segment.mode == mode:
                out[segment.start : segment.stop] = True
        return out


def lay_out(
    n: int,
    pauses: int,
    mode_switches: int,
    modes: tuple[str, ...],
    rng: np.random.Generator,
    *,
    settle_ticks: int = 0,
    end_mode: str | None = None,
) -> Timeline:
    """A timeline of ``n`` ticks with ``pauses`` pauses and ``mode_switches`` switches
    among ``modes`` (starting in the first), ending with ``settle_ticks`` neutral ticks;
    ``end_mode``: the mode its last segment must be in (when the system has it).

    Fewer pauses or switches are laid out when the ticks cannot hold them (a short
    trial): the result's ``pauses`` and ``mode_switches`` say what it has.
    """
    switches = mode_switches if len(modes) > 1 else 0
    if end_mode in modes and len(modes) == 2 and (modes[switches % 2] != end_mode):
        switches += 1 if switches == 0 or rng.random() < 0.5 else -1  # one more or one fewer: the mean stays
    pauses = max(pauses, switches)
    controlled = n - 1 - settle_ticks
    earliest, latest = (round(seconds / CONTROL_DT_S) for seconds in REACTION_S)
    reaction = min(int(rng.integers(earliest, latest)), controlled // 8)
    while True:
        gaps = int(rng.poisson(GAPS_PER_PAUSE * pauses))
        pause_lengths = np.minimum(PAUSE_TICKS + rng.exponential(PAUSE_MEAN_TICKS, pauses), PAUSE_MAX_TICKS)
        gap_lengths = rng.integers(GAP_TICKS[0], GAP_TICKS[1] + 1, gaps)
        segments = pauses + gaps + 1
        room = controlled - reaction - segments * MIN_SEGMENT_TICKS
        neutral = pause_lengths.astype(int).sum() + gap_lengths.sum()
        if neutral > room / 2 and pauses:  # more than half the trial at rest: shorten the pauses
            pause_lengths = np.maximum(pause_lengths * (room / 2 / max(neutral, 1)), PAUSE_TICKS)
            neutral = pause_lengths.astype(int).sum() + gap_lengths.sum()
        if neutral <= room:
            break
        pauses, switches = max(pauses - 1, 0), min(switches, max(pauses - 1, 0))
    lengths = _split(controlled - reaction - int(neutral), segments, rng)
    kinds = [True] * pauses + [False] * gaps
    rests = list(pause_lengths.astype(int)) + list(gap_lengths)
    order = rng.permutation(len(kinds))
    switch_at = set(rng.choice(pauses, size=switches, replace=False).tolist()) if switches else set()
    return _build(
        n,
        reaction,
        lengths,
        [kinds[i] for i in order],
        [int(rests[i]) for i in order],
        [i in switch_at for i in order],
        modes,
    )


def _split(total: int, parts: int, rng: np.random.Generator) -> list[int]:
    """``total`` ticks in ``parts`` lengths of at least MIN_SEGMENT_TICKS, at random."""
    spare = total - parts * MIN_SEGMENT_TICKS
    shares = rng.dirichlet(np.full(parts, 3.0)) * spare
    lengths = np.floor(shares).astype(int) + MIN_SEGMENT_TICKS
    lengths[: spare - (lengths.sum() - parts * MIN_SEGMENT_TICKS)] += 1
    return lengths.tolist()


def _build(
    n: int,
    reaction: int,
    lengths: list[int],
    pause_kinds: list[bool],
    rests: list[int],
    switch: list[bool],
    modes: tuple[str, ...],
) -> Timeline:
    mode_of = [modes[0]] * n
    timeline = Timeline(n, [], [], mode_of)
    cursor, current = 1 + reaction, 0
    pause_index = iter(range(len(pause_kinds)))
    for number, length in enumerate(lengths):
        timeline.segments.append(Segment(cursor, cursor + length, modes[current]))
        cursor += length
        if number == len(lengths) - 1:
            break
        index = next(pause_index)
        interval = Interval(cursor, cursor + rests[index], pause_kinds[index])
        timeline.intervals.append(interval)
        if switch[index]:
            pressed = interval.stop - PRESS_TICKS - 2
            current = (current + 1) % len(modes)
            timeline.press(pressed, "mode")
            mode_of[pressed:] = [modes[current]] * (n - pressed)
        cursor = interval.stop
    return timeline
