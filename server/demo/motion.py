"""A simulated trial's tick records: every field a live trial's log has, synthesized
(no physics) from the trial's real start (tick 0: the scene reset with the trial's
seed and noise) and a :class:`~server.demo.timeline.Timeline`.

The pinch point follows a smooth path (a cubic spline through the task's waypoints)
while the stick is deflected in the translation mode, the tool turns while it is
deflected in the rotation mode, and both stand still at rest; the stick's axes point
the way the pinch goes. The gripper closes and opens at the task's waypoints. The
logs are plausible, not re-simulatable: a replay of them drives another path.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from server.demo.path import drive_path
from server.demo.timeline import Timeline
from server.teleop import CONTROL_DT_S

STICK_NOISE = 0.02
"""The hand's tremor on the axes (standard deviation, of full deflection)."""
INPUT_HZ = 60.0
"""How often the page sends the stick (the browser's animation frames, README: about 60 a second)."""
GRIPPER_TAU_S = 0.08
"""The fingers' time constant [s] (they close in about a quarter second)."""


@dataclass(frozen=True)
class Waypoint:
    """A point the pinch passes [m, base frame]; ``grip``: the gripper closes or opens there."""

    pos: np.ndarray
    grip: str | None = None


@dataclass
class Motion:
    """What a task asks of the arm: the ``waypoints`` after the start, the tool's turn
    (``turn_rad`` about ``turn_axis``, base frame) over the rotation mode's input, the
    fingers' closure on what they grasp (``closure``), and the task's ``progress``
    records from the synthesized trajectory."""

    waypoints: list[Waypoint]
    turn_rad: float
    turn_axis: np.ndarray
    closure: float
    progress: Callable[[Trajectory], list[dict[str, Any]]]
    settle_s: float = 0.0
    """Neutral stick at the end before the task succeeds [s] (a banana coming to rest)."""
    end_mode: str | None = None
    """The mode the trial ends in (cereal: poured in the rotation mode)."""


@dataclass
class Trajectory:
    """The synthesized trial, as arrays over its ``n`` ticks."""

    t: np.ndarray  # (n,) [s]
    along: np.ndarray  # (n,) how far along the path, 0 ... reach
    turned: np.ndarray  # (n,) how far through the turn, 0 ... reach
    pinch_pos: np.ndarray  # (n, 3) [m] base frame
    gripper_command: np.ndarray  # (n,)
    holding: np.ndarray  # (n,) bool: closed on what the task grasps
    success: np.ndarray  # (n,) bool
    start: Mapping[str, Any]
    """Tick 0's record (its ``progress`` the task's real start)."""


def synthesize(
    start: Mapping[str, Any],
    timeline: Timeline,
    motion: Motion,
    rng: np.random.Generator,
    *,
    reach: float,
    success: bool,
    cap_m_s: float,
) -> list[dict[str, Any]]:
    """The trial's records, tick 0 (``start``, a real reset's record) first.

    ``reach``: how far through the task the trial gets (1: done; a timeout less);
    ``success``: whether the last tick succeeds; ``cap_m_s``: the pinch's speed cap
    [m/s]. Raises :class:`~server.demo.path.PathTooLongError` when the task's way
    cannot be driven within the cap in the trial's time."""
    n = timeline.n
    t = np.round(np.arange(n) * CONTROL_DT_S, 6)
    envelope = timeline.envelope()
    turned = _progress(envelope * timeline.in_mode("rotation"), reach)
    waypoints = [(waypoint.pos, waypoint.grip) for waypoint in motion.waypoints]
    path = drive_path(np.asarray(start["pinch_pos"]), waypoints, timeline, reach, cap_m_s, rng)
    along, pinch = path.along, path.pinch
    command, holding = _gripper(timeline, path.arrivals, float(start["gripper_command"]))
    succeeded = np.zeros(n, dtype=bool)
    succeeded[-1] = success
    trajectory = Trajectory(t, along, turned, pinch, command, holding, succeeded, start)
    axes = _axes(timeline, envelope, path.deflection, pinch, rng)
    q, qd = _joints(np.asarray(start["q"]), along, turned, rng)
    quat = _turn(np.asarray(start["pinch_quat"]), motion.turn_axis, motion.turn_rad * turned)
    gripper = _fingers(command, motion.closure, float(start["gripper"]), holding, t)
    progress = motion.progress(trajectory)
    buttons = [timeline.buttons.get(i, []) for i in range(n)]
    columns = zip(
        range(n),
        t.tolist(),
        axes.tolist(),
        buttons,
        timeline.modes,
        q.tolist(),
        qd.tolist(),
        gripper.tolist(),
        command.tolist(),
        pinch.tolist(),
        quat.tolist(),
        succeeded.tolist(),
        progress,
        strict=True,
    )
    records = [
        {
            "tick": i,
            "t": t_s,
            "axes": a,
            "buttons": b,
            "present": True,
            "mode": m,
            "q": q_i,
            "qd": qd_i,
            "gripper": g,
            "gripper_command": c,
            "pinch_pos": p,
            "pinch_quat": o,
            "success": s,
            "progress": r,
        }
        for i, t_s, a, b, m, q_i, qd_i, g, c, p, o, s, r in columns
    ]
    records[0] = {**{key: records[0][key] for key in ("tick", "buttons", "present")}, **_start_fields(start)}
    return records


def _start_fields(start: Mapping[str, Any]) -> dict[str, Any]:
    fields = ("t", "axes", "mode", "q", "qd", "gripper", "gripper_command", "pinch_pos", "pinch_quat")
    return {key: start[key] for key in (*fields, "success", "progress")}


def _progress(rate: np.ndarray, reach: float) -> np.ndarray:
    """(n,) 0 ... ``reach``: the running share of ``rate`` (0 where there is none)."""
    total = rate.sum()
    if total <= 0.0:
        return np.zeros_like(rate)
    return np.cumsum(rate) / total * reach


def _gripper(
    timeline: Timeline, arrivals: list[tuple[int, str | None]], first: float
) -> tuple[np.ndarray, np.ndarray]:
    """(n,) the gripper command and (n,) whether the fingers hold the task's object:
    each gripping waypoint pressed in the neutral moment after the arm stops there (the
    last one's after the last input)."""
    command = np.full(timeline.n, first)
    holding = np.full(timeline.n, first > 0.5)
    after_input = min(timeline.segments[-1].stop + 1, timeline.n - 1) if timeline.segments else timeline.n - 1
    for tick, grip in arrivals:
        if grip is None:
            continue
        pressed = next((i.start + 1 for i in timeline.intervals if i.start > tick), after_input)
        timeline.press(pressed, grip)
        command[pressed:] = 1.0 if grip == "close" else 0.0
        holding[pressed:] = grip == "close"
    return command, holding


def _axes(
    timeline: Timeline,
    envelope: np.ndarray,
    deflection: np.ndarray,
    pinch: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """(n, 3) the stick: in translation, pushed ``deflection`` the way the pinch goes
    ([x right, y forward, twist] from the base frame's -y, x and z); in rotation,
    ``envelope`` in a direction of its own per segment; 0 at rest."""
    velocity = np.gradient(pinch, axis=0)
    stick = np.stack([-velocity[:, 1], velocity[:, 0], velocity[:, 2]], axis=1)
    axes = np.zeros((timeline.n, 3))
    for segment in timeline.segments:
        ticks = slice(segment.start, segment.stop)
        length = segment.stop - segment.start
        if segment.mode == "translation":
            way = stick[ticks]
            norm = np.linalg.norm(way, axis=1, keepdims=True)
            fallback = _unit(rng.normal(size=3))
            direction = np.where(norm > 1e-9, way / np.maximum(norm, 1e-12), fallback)
            push = deflection[ticks, None]
        else:
            direction = np.repeat(_unit(rng.normal(size=3))[None, :], length, axis=0)
            push = envelope[ticks, None]
        sampled = np.clip(push * direction + rng.normal(0.0, STICK_NOISE, (length, 3)), -1.0, 1.0)
        axes[ticks] = sampled[_latest_sample(length)]
    return axes


def _latest_sample(ticks: int) -> np.ndarray:
    """(ticks,) for each tick of a segment, the tick whose sample it takes: the page
    sends the stick INPUT_HZ times a second, and a tick takes the latest sample (the
    input latch), so at 100 Hz some samples serve two ticks."""
    sample = np.floor(np.arange(ticks) * CONTROL_DT_S * INPUT_HZ)  # the sample each tick takes
    return np.ceil(sample / (CONTROL_DT_S * INPUT_HZ) - 1e-9).astype(int)  # the tick it came in


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / np.linalg.norm(vector)


def _joints(
    q0: np.ndarray, along: np.ndarray, turned: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(n, 7) joint positions [rad] moving smoothly with the path and the turn (the
    wrist's last three joints with the turn), and (n, 7) their velocities [rad/s]."""
    reach_rad = rng.uniform(-0.5, 0.5, 7) * np.array([1, 1, 1, 1, 0.3, 0.3, 0.3])
    turn_rad = rng.uniform(-0.8, 0.8, 7) * np.array([0, 0, 0, 0.1, 1, 1, 1])
    q = q0[None, :] + along[:, None] * reach_rad + turned[:, None] * turn_rad
    return q, np.gradient(q, CONTROL_DT_S, axis=0)


def _turn(quat0: np.ndarray, axis: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """(n, 4) wxyz: ``quat0`` turned by ``angle_rad`` (n,) about ``axis`` (base frame)."""
    unit = axis / np.linalg.norm(axis)
    half = angle_rad / 2
    w, v = np.cos(half), np.sin(half)[:, None] * unit[None, :]
    w0, v0 = quat0[0], quat0[1:]
    out_w = w * w0 - v @ v0
    out_v = w[:, None] * v0[None, :] + w0 * v + np.cross(v, v0[None, :])
    return np.column_stack([out_w, out_v])


def _fingers(
    command: np.ndarray, closure: float, first: float, holding: np.ndarray, t: np.ndarray
) -> np.ndarray:
    """(n,) the measured closure: toward the command with the fingers' time constant from
    each change, stopped at ``closure`` on an object (a task that starts holding one
    keeps its start's closure)."""
    held = first if first > 0.5 else closure
    target = np.where(command > 0.5, np.where(holding, held, 1.0), 0.0)
    out = np.empty(len(t))
    level = first
    bounds = [0, *(np.flatnonzero(np.diff(target)) + 1).tolist(), len(t)]
    for begin, end in itertools.pairwise(bounds):
        goal = target[begin]
        out[begin:end] = goal + (level - goal) * np.exp(-(t[begin:end] - t[begin]) / GRIPPER_TAU_S)
        level = out[end - 1]
    return out
