"""A trial's metrics, from its log of control ticks (shared/reference/study-instruments.md).

A log is a sequence of tick records in time order, each with ``t`` [s], ``mode``,
``axes`` ([x, y, twist] as the control system took them, after the dead zone),
``pinch_pos`` ((3,) base frame [m]) and ``success``: the lines of `pointandgo
drive`, or a trial's exported log. The first record is the trial's start.

- Completion time: from the first record to the first at which the task
  succeeds, else to the last. The trial is over then: every other metric
  counts up to that record too.
- Mode switches: each change of mode from one record to the next.
- Pauses: the stick back at neutral (all three axes 0) for at least the pause
  threshold, between two periods of input; not before the first input nor
  after the last. A run of neutral records lasts from the last input record
  before it to its own last record.
- Path length of the pinch point; time in each mode (each record's interval
  counts for the mode it ends in: a switch acts from the tick it is pressed).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

DEFAULT_PAUSE_S = 0.1
"""The pause threshold when a study sets none (the reference's suggested 100 ms)."""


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

    def as_record(self) -> dict[str, Any]:
        return asdict(self)


Record = Mapping[str, Any]
FIELDS = ("t", "mode", "axes", "pinch_pos", "success")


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
    )


def _pauses(trial: Sequence[Record], threshold_s: float) -> int:
    """Runs of neutral records lasting at least ``threshold_s``, each between two inputs."""
    pauses = 0
    last_input_t: float | None = None  # the t of the latest record with input
    neutral_until_t: float | None = None  # the t of the latest neutral record after it
    for record in trial:
        if any(record["axes"]):
            if last_input_t is not None and neutral_until_t is not None:
                pauses += neutral_until_t - last_input_t >= threshold_s - 1e-9  # t's rounding
            last_input_t, neutral_until_t = float(record["t"]), None
        elif last_input_t is not None:
            neutral_until_t = float(record["t"])
    return pauses
