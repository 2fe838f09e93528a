"""How long a participant's study takes, estimated from its plan: the welcome page
says it (docs/study.md, "How long the study takes").

The estimate is this project's, not a measurement: each step gets an allowance for
reading and answering (:data:`STEP_ALLOWANCE_S`), and each run of a trial step its
time on top: a third of the time limit for the estimate (:data:`TYPICAL_RUN_SHARE`),
the whole limit for the longest it can take. A tutorial's free practice has no limit:
its allowance covers it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from study.protocol.flow import Step, StepKind, plan
from study.protocol.presets import Preset

STEP_ALLOWANCE_S: dict[StepKind, float] = {
    "welcome": 60.0,  # one short page
    "consent": 180.0,  # a page of text to read before agreeing
    "about_you": 60.0,  # five optional questions
    "joystick": 180.0,  # connecting the device, moving it, checking each control
    "tutorial": 300.0,  # a page of how the system works, then free practice
    "trial": 30.0,  # the instruction and Start before the run, the end after it
    "tlx": 120.0,  # six 21-mark scales (NASA-TLX), each with its question
    "likert": 60.0,  # five 7-point items
    "ranking": 60.0,  # the systems in order
    "preference": 30.0,  # one choice
    "finish": 0.0,  # the last page: the study is over
}
"""The time a participant spends on each kind of step besides a trial's run [s]: this
project's allowances, not measured."""
TYPICAL_RUN_SHARE = 1 / 3
"""A run is estimated at this share of its time limit. Every built-in preset's limit
is three times the slowest mean completion time the paper reports for its study
(study/protocol/presets/*.toml), so a third is the slowest system's mean: an estimate
on the long side for the faster systems."""
ROUND_TO_S = 300.0
"""What a participant is told is rounded up to 5 minutes."""


@dataclass(frozen=True)
class DurationEstimate:
    """A study's length for one participant [s], breaks not counted: ``typical_s``
    with each run at :data:`TYPICAL_RUN_SHARE` of its limit, ``longest_s`` with every
    run lasting until its limit."""

    typical_s: float
    longest_s: float


def estimate_duration(steps: Sequence[Step], trial_time_limit_s: float) -> DurationEstimate:
    """The estimate for a participant whose plan is ``steps``, whose trials end by
    ``trial_time_limit_s`` [s] at the latest."""
    pages_s = sum(STEP_ALLOWANCE_S[step.kind] for step in steps)
    runs = sum(step.kind == "trial" for step in steps)
    return DurationEstimate(
        typical_s=pages_s + runs * TYPICAL_RUN_SHARE * trial_time_limit_s,
        longest_s=pages_s + runs * trial_time_limit_s,
    )


def preset_duration(preset: Preset) -> DurationEstimate:
    """The estimate for any participant of ``preset`` (every order of its systems and
    tasks gives a plan of the same steps)."""
    steps = plan(preset, preset.system_names, preset.task_names)
    return estimate_duration(steps, preset.settings.trial_time_limit_s)


def rounded_minutes(seconds: float) -> int:
    """``seconds`` in whole minutes, rounded up to :data:`ROUND_TO_S` (a participant
    plans for the end, not the middle)."""
    return int(math.ceil(seconds / ROUND_TO_S) * ROUND_TO_S / 60)
