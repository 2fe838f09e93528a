"""The pinch point's way through a task's waypoints: a straight leg to each (with a
slight bend, as a hand drives it), stopping there, driven within the speed cap.

Each leg is driven by the translation-mode input between two stops (the ends of
input segments); along it the pinch goes as fast as the stick is deflected, so its
speed is the deflection times the cap, and a leg that needs more speed than a
gentle push gives is driven with the stick further over. A leg the ticks cannot
drive even at full deflection is a :class:`PathTooLongError`: the trial needs
more time (or, a timeout, gets less far).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from server.demo.timeline import Timeline
from server.teleop import CONTROL_DT_S

SPEED_MARGIN = 0.97
"""Legs are planned within this share of the speed cap (their bend adds under 1 %)."""
BEND = 0.015
"""A leg's bend: its largest distance from the straight line, a share of its length."""
LEAST_DEFLECTION = 0.3
"""The stick is pushed at least this far (of the envelope) while the pinch moves."""
RAMP_TICKS = 10
"""The pinch gathers speed over this many ticks of a run of input, and loses it over as
many before the run ends: at most a tenth of the cap per tick (1 m/s² at 0.1 m/s, the
control systems' own acceleration), where a run starting at its full push would jump."""


class PathTooLongError(ValueError):
    """The waypoints cannot be reached within the speed cap in the ticks there are."""


@dataclass(frozen=True)
class Target:
    """Where a leg ends: ``share`` of the whole path's length, ``pos`` [m], its ``grip``."""

    share: float
    pos: np.ndarray
    grip: str | None


@dataclass(frozen=True)
class Path:
    """The pinch's way over a trial's ticks: ``along`` (n,) the share of the path done,
    ``pinch`` (n, 3) [m, base frame], ``deflection`` (n,) how far the stick is pushed
    on translation ticks, and ``arrivals``: (tick, grip) where the arm stopped at a
    waypoint."""

    along: np.ndarray
    pinch: np.ndarray
    deflection: np.ndarray
    arrivals: list[tuple[int, str | None]]


def drive_path(
    start: np.ndarray,
    waypoints: Sequence[tuple[np.ndarray, str | None]],
    timeline: Timeline,
    reach: float,
    cap_m_s: float,
    rng: np.random.Generator,
) -> Path:
    """The way from ``start`` through ``waypoints`` ((position, grip) pairs) as far as
    ``reach`` (a share of the whole way), over ``timeline``'s translation input."""
    n = timeline.n
    rate = timeline.envelope() * timeline.in_mode("translation")
    stops = [segment.stop - 1 for segment in timeline.segments if segment.mode == "translation"]
    path = Path(np.zeros(n), np.repeat(start[None, :], n, axis=0), np.zeros(n), [])
    if not waypoints or not stops:
        return path
    targets = _targets(start, waypoints, reach)
    chosen = _stops(targets, stops, np.cumsum(rate))
    tick, position, share = 0, start, 0.0
    for target, stop in chosen:
        ticks = slice(tick + 1, stop + 1)
        _leg(path, ticks, rate[ticks], position, target.pos, (share, target.share), cap_m_s, rng)
        path.arrivals.append((stop, target.grip))
        tick, position, share = stop, target.pos, target.share
    path.along[tick + 1 :] = share
    path.pinch[tick + 1 :] = position
    return path


def _targets(
    start: np.ndarray, waypoints: Sequence[tuple[np.ndarray, str | None]], reach: float
) -> list[Target]:
    """The waypoints reached, and for ``reach`` < 1 the point on the way where it ends."""
    points = np.vstack([start, *(pos for pos, _ in waypoints)])
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    shares = np.concatenate([[0.0], np.cumsum(lengths) / max(lengths.sum(), 1e-9)])
    shares[-1] = 1.0
    targets = [
        Target(float(shares[j]), points[j], waypoints[j - 1][1])
        for j in range(1, len(points))
        if shares[j] <= reach + 1e-12
    ]
    if reach < 1.0 and (not targets or targets[-1].share < reach):
        after = int(np.searchsorted(shares, reach))
        part = (reach - shares[after - 1]) / max(shares[after] - shares[after - 1], 1e-12)
        targets.append(Target(reach, points[after - 1] + part * (points[after] - points[after - 1]), None))
    return targets


def _stops(targets: list[Target], stops: list[int], done: np.ndarray) -> list[tuple[Target, int]]:
    """Each target's stop tick: the last one at the last stop, the others at the stops
    whose share of the input is nearest their share of the way (in order, one each);
    when there are fewer stops than targets, waypoints that do not grip go first."""
    kept = list(targets[:-1])
    while len(kept) > len(stops) - 1:
        plain = [i for i, target in enumerate(kept) if target.grip is None]
        kept.pop(plain[-1] if plain else -1)
    total = done[-1]
    reach = targets[-1].share
    input_share = done[stops] / total
    chosen: list[tuple[Target, int]] = []
    first = 0
    for number, target in enumerate(kept):
        last = len(stops) - 1 - (len(kept) - number)  # leave a stop for each one after it
        candidates = np.arange(first, last + 1)
        best = int(candidates[np.argmin(np.abs(input_share[candidates] - target.share / reach))])
        chosen.append((target, stops[best]))
        first = best + 1
    return [*chosen, (targets[-1], stops[-1])]


def _leg(
    path: Path,
    ticks: slice,
    rate: np.ndarray,
    begin: np.ndarray,
    end: np.ndarray,
    shares: tuple[float, float],
    cap_m_s: float,
    rng: np.random.Generator,
) -> None:
    """Drive one leg over ``ticks`` (the input envelope ``rate`` on them)."""
    length = float(np.linalg.norm(end - begin))
    ramp = _ramps(rate > 0)
    unramped = _pushed(rate, length / (cap_m_s * SPEED_MARGIN * CONTROL_DT_S), ramp)
    push = unramped * ramp
    cumulative = np.cumsum(push)
    moved = float(cumulative[-1]) if len(push) else 0.0
    done = cumulative / moved if moved > 0 else np.ones(len(push))  # ends at 1.0 exactly
    way = (end - begin) / max(length, 1e-12)
    across = np.cross(way, rng.normal(size=3))
    across /= max(float(np.linalg.norm(across)), 1e-12)
    bend = BEND * length * np.sin(np.pi * done) * np.sin(np.pi * rng.uniform(0.5, 1.0) * done)
    path.pinch[ticks] = begin + np.outer(done, end - begin) + np.outer(bend, across)
    path.along[ticks] = shares[0] + (shares[1] - shares[0]) * done
    speed_m_s = length * push / max(moved, 1e-12) / CONTROL_DT_S
    path.deflection[ticks] = np.where(
        push > 0, np.maximum(speed_m_s / cap_m_s, LEAST_DEFLECTION * unramped), 0.0
    )


def _ramps(moving: np.ndarray) -> np.ndarray:
    """(n,) 0 ... 1: over each run of consecutive ``moving`` ticks, a rise over its first
    RAMP_TICKS ticks and a fall over its last (a short run peaks lower); 0 elsewhere."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], moving.astype(np.int8), [0]])))
    out = np.zeros(len(moving))
    for start, stop in zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True):
        k = np.arange(stop - start)
        out[start:stop] = np.minimum(1.0, np.minimum(k + 1, stop - start - k) / RAMP_TICKS)
    return out


def _pushed(rate: np.ndarray, needed: float, ramp: np.ndarray) -> np.ndarray:
    """``rate`` scaled up (each tick at most 1) until, times ``ramp``, its largest share
    of the sum is at most 1 / ``needed``: the leg's fastest tick within the cap."""
    moving = rate > 0
    if needed <= 0 or not moving.any():
        return rate
    if ramp.sum() < needed:
        raise PathTooLongError(f"a leg needs {needed:.0f} ticks at full speed, it has {ramp.sum():.0f}")

    def fits(gain: float) -> bool:
        scaled = np.minimum(1.0, gain * rate) * ramp
        return bool(scaled.max() * needed <= scaled.sum())

    low, high = 1.0, 1.0 / rate[moving].min()
    if fits(low):
        return rate
    for _ in range(40):
        middle = (low + high) / 2
        low, high = (low, middle) if fits(middle) else (middle, high)
    return np.minimum(1.0, high * rate)
