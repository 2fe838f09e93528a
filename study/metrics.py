"""A trial's metrics, from its log of control ticks (shared/reference/study-instruments.md).

A log is a sequence of tick records in time order, each with ``t`` [s], ``mode``,
``axes`` ([x, y, twist] of the sample the tick took, after the dead zone),
``present`` (whether input had arrived within the input timeout), ``pinch_pos``
((3,) base frame [m]) and ``success``: the lines of `pointandgo drive`, or a
trial's exported log. The first record is the trial's start.

- Completion time: from the first record to the first at which the task
  succeeds, else to the last. The trial is over then: every other metric
  counts up to that record too.
- Mode switches: each change of mode from one record to the next.
- Pauses: the stick back at neutral (all three axes 0) for at least the pause
  threshold, between two periods of input; not before the first input nor
  after the last. A run of neutral records lasts from the last input record
  before it to its own last record. A record without input present (a stall:
  no input arrived within the input timeout, so its axes are 0 though nobody
  released the stick) is neither input nor neutral: a stall neither ends a run
  nor starts one, and its time does not count toward a run's length. A run that
  spans a stall is one pause if the time it was seen at neutral, on both sides
  of the stall, reaches the threshold; a held stick with a stall in it makes
  none. Each record's interval counts for the record it ends in, as below.
- Path length of the pinch point; time in each mode (each record's interval
  counts for the mode it ends in: a switch acts from the tick it is pressed).
- The rotation task's first entry into the target: from the first record to the
  first at which the laser dot is inside the target circle (its ``progress``
  ``dot_to_target_m`` at most the circle's radius); None in every other task's log
  and in a rotation trial whose dot never got there. The rotation task succeeds
  once the dot has stayed inside for 1 s, so its completion time counts that dwell
  (this project's choice: docs/study.md); the first entry says when the dot
  first got there.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

METRICS_VERSION = 2
"""The version of these definitions, stored with each trial's metrics (Trial.metrics_version):
bumped when a definition changes, so that metrics counted under two are never mixed up
unnoticed. 2: stalls (records with no input present) are left out of the pauses; 1 counted
them as a neutral stick."""
DEFAULT_PAUSE_S = 0.1
"""The pause threshold when a study sets none (the reference's suggested 100 ms)."""
T_ROUNDING_S = 1e-9
"""A record's ``t`` is a decimal rounded to the microsecond (server/teleop.py
``Tick.as_record``); the difference of two of them is off its decimal value by the
float64 rounding of each, under 1e-12 s within an hour's trial (0.30 - 0.20 is
0.09999999999999998). A span counts as at least a threshold when it is within this
of it: far below a microsecond, far above the rounding."""

ROTATION_TARGET_RADIUS_M = 0.03
"""The rotation task's target circles' radius (scenes.tasks.rotation.TARGET_RADIUS_M:
this package does not import scenes; a test checks they agree)."""
ROTATION_DISTANCE_KEY = "dot_to_target_m"
"""The rotation task's progress key of the laser dot's distance from the target's
centre [m], on the board's face (scenes/tasks/rotation.py ``observe``)."""


class MetricsError(ValueError):
    """A log the metrics cannot be computed from; the message names the record."""


@dataclass(frozen=True)
class TrialMetrics:
    completion_time_s: float
    mode_switches: int
    pauses: int
    path_length_m: float
    time_in_mode_s: dict[str, float]
    success: bool
    first_target_entry_s: float | None = None
    """The rotation task's only: [s] from the start to the dot's first entry into the target."""

    def as_record(self) -> dict[str, Any]:
        return asdict(self)


Record = Mapping[str, Any]
FIELDS = ("t", "mode", "axes", "present", "pinch_pos", "success")


def trial_metrics(records: Sequence[Record], pause_threshold_s: float = DEFAULT_PAUSE_S) -> TrialMetrics:
    """The metrics of one trial's log (see the module's definitions)."""
    if not records:
        raise MetricsError("the log has no records")
    if not (math.isfinite(pause_threshold_s) and pause_threshold_s > 0.0):
        raise MetricsError(f"the pause threshold must be a positive time in seconds, got {pause_threshold_s}")
    for number, record in enumerate(records, start=1):
        missing = [field for field in FIELDS if field not in record]
        if missing:
            raise MetricsError(f"record {number} has no {', '.join(missing)}")
        if number > 1 and record["t"] < records[number - 2]["t"]:
            raise MetricsError(f"record {number}: t {record['t']} is before the previous record's")
    end = next((i for i, record in enumerate(records) if record["success"]), len(records) - 1)
    trial = records[: end + 1]
    time_in_mode: dict[str, float] = {}
    path_m = 0.0
    for before, after in itertools.pairwise(trial):
        time_in_mode[after["mode"]] = time_in_mode.get(after["mode"], 0.0) + after["t"] - before["t"]
        path_m += math.dist(before["pinch_pos"], after["pinch_pos"])
    return TrialMetrics(
        completion_time_s=trial[-1]["t"] - trial[0]["t"],
        mode_switches=sum(a["mode"] != b["mode"] for a, b in itertools.pairwise(trial)),
        pauses=_pauses(trial, pause_threshold_s),
        path_length_m=path_m,
        time_in_mode_s=time_in_mode,
        success=bool(trial[-1]["success"]),
        first_target_entry_s=_first_target_entry(trial),
    )


def _first_target_entry(trial: Sequence[Record]) -> float | None:
    """[s] from the first record to the first whose laser dot is inside the rotation
    task's target; None if no record's is (every other task's log has no such distance)."""
    for record in trial:
        progress = record.get("progress")
        distance = progress.get(ROTATION_DISTANCE_KEY) if isinstance(progress, Mapping) else None
        if distance is not None and distance <= ROTATION_TARGET_RADIUS_M:
            return float(record["t"] - trial[0]["t"])
    return None


def _pauses(trial: Sequence[Record], threshold_s: float) -> int:
    """Runs of neutral records seen for at least ``threshold_s``, each between two inputs;
    records without input present (stalls) are skipped, their time left out of the run."""
    pauses = 0
    last_input_t: float | None = None  # the t of the latest record with input
    neutral_until_t: float | None = None  # the t of the latest neutral record after it
    stalled_s = 0.0  # stalled time between the two
    stall_from_t: float | None = None  # the t of the last present record before a stall
    before_t = float(trial[0]["t"])
    for record in trial:
        t = float(record["t"])
        if not record["present"]:
            stall_from_t = before_t if stall_from_t is None else stall_from_t
            before_t = t
            continue
        stall_s = 0.0 if stall_from_t is None else before_t - stall_from_t
        stall_from_t, before_t = None, t
        if any(record["axes"]):
            if last_input_t is not None and neutral_until_t is not None:
                pauses += neutral_until_t - last_input_t - stalled_s >= threshold_s - T_ROUNDING_S
            last_input_t, neutral_until_t, stalled_s = t, None, 0.0
        elif last_input_t is not None:
            neutral_until_t, stalled_s = t, stalled_s + stall_s
    return pauses
