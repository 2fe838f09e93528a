"""A simulated participant's answers: demographics, the joystick page, NASA-TLX marks
and Likert points that go with the system (and with how the block went), and the
final ranking or preference. Each is a body that ``complete_step`` accepts as a
participant's page would send it."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from server.demo.profiles import LIKERT_MEANS, PREFERENCE_WEIGHTS
from study.protocol.questionnaires import EXPERIENCE, LIKERT_ITEMS, LIKERT_POINTS, TLX_MARKS, TLX_SUBSCALES

TLX_OFFSETS = {"mental": 8, "physical": -14, "temporal": -4, "performance": -2, "effort": 9, "frustration": 3}
"""How far each subscale sits from a person's overall workload (an estimate; they sum
to 0, so the raw TLX, the mean, is the overall workload)."""
TLX_SPREAD = 9.0
"""Spread of a subscale around it [points of 100]."""
WORKLOAD_PER_SLOWNESS = 12.0
"""Raw TLX points per unit of log completion time above the condition's mean: a block
that went slowly feels more demanding."""
LIKERT_SPREAD = 0.6
LIKERT_PER_WORKLOAD = 0.04
"""Likert points fewer per TLX point of workload above the condition's mean."""
UNANSWERED = 0.08
"""The chance that a demographic question is left unanswered (every one is optional)."""
GENDERS = ("woman", "man", "non-binary", "prefer not to say")
DEAD_ZONES = (0.05, 0.08, 0.1, 0.12)
"""Dead zones a participant sets on the joystick page (fractions of full deflection)."""


@dataclass(frozen=True)
class Person:
    """A simulated participant's leanings, drawn once: ``skill`` (log time, < 0 faster),
    ``workload`` (TLX points) and ``liking`` (Likert points) about their means."""

    skill: float
    workload: float
    liking: float

    @classmethod
    def draw(cls, rng: np.random.Generator) -> Person:
        return cls(
            skill=float(rng.normal()),
            workload=float(rng.normal(0.0, 6.0)),
            liking=float(rng.normal(0.0, 0.5)),
        )


def demographics(rng: np.random.Generator) -> dict[str, Any]:
    answers: dict[str, Any] = {
        "age": int(np.clip(round(rng.gamma(4.0, 2.5) + 18), 18, 75)),
        "gender": str(rng.choice(GENDERS, p=[0.45, 0.45, 0.05, 0.05])),
        "handedness": str(rng.choice(["right", "left", "both"], p=[0.85, 0.12, 0.03])),
        "robot_experience": str(rng.choice(EXPERIENCE, p=[0.45, 0.3, 0.18, 0.07])),
        "joystick_experience": str(rng.choice(EXPERIENCE, p=[0.15, 0.3, 0.35, 0.2])),
    }
    return {key: value for key, value in answers.items() if rng.random() >= UNANSWERED}


def joystick(rng: np.random.Generator) -> dict[str, Any]:
    return {"mapping": None, "dead_zone": float(rng.choice(DEAD_ZONES))}


def tlx(rng: np.random.Generator, person: Person, raw_tlx: float, slowness: float) -> dict[str, int]:
    """The six marks around the condition's mean ``raw_tlx``, the person's leaning and
    ``slowness`` (the block's mean log time above the condition's)."""
    overall = raw_tlx + person.workload + WORKLOAD_PER_SLOWNESS * slowness + rng.normal(0.0, 4.0)
    marks = np.array(TLX_MARKS)
    answers = {}
    for subscale in TLX_SUBSCALES:
        value = overall + TLX_OFFSETS[subscale.key] + rng.normal(0.0, TLX_SPREAD)
        answers[subscale.key] = int(marks[np.argmin(np.abs(marks - value))])
    return answers


def likert(rng: np.random.Generator, person: Person, system: str, extra_workload: float) -> dict[str, int]:
    """The five points around the system's means, less for a block felt as demanding
    (``extra_workload``: its raw TLX above the condition's mean)."""
    return likert_around(rng, person, LIKERT_MEANS.get(system, LIKERT_MEANS["cartesian"]), extra_workload)


def likert_around(
    rng: np.random.Generator, person: Person, means: Mapping[str, float], extra_workload: float
) -> dict[str, int]:
    """The five points around ``means`` (item key -> points), as :func:`likert`."""
    shift = person.liking - LIKERT_PER_WORKLOAD * extra_workload
    low, high = LIKERT_POINTS.start, LIKERT_POINTS.stop - 1
    return {
        item.key: int(np.clip(round(means[item.key] + shift + rng.normal(0.0, LIKERT_SPREAD)), low, high))
        for item in LIKERT_ITEMS
    }


def ranking(rng: np.random.Generator, labels: dict[str, str]) -> list[str]:
    """The labels of the systems (real name -> label), best first: each place drawn in
    turn from the systems left, in proportion to how often the paper's participants
    preferred them (a Plackett-Luce draw)."""
    left = list(labels)
    order: list[str] = []
    while left:
        weights = np.array([PREFERENCE_WEIGHTS.get(system, 1.0) for system in left])
        chosen = left.pop(int(rng.choice(len(weights), p=weights / weights.sum())))
        order.append(labels[chosen])
    return order


def preferred(rng: np.random.Generator, labels: dict[str, str]) -> str:
    return ranking(rng, labels)[0]


def mean_log_ratio(times_s: Sequence[float], mean_s: float) -> float:
    """How much slower than ``mean_s`` the trials were, as their mean log ratio."""
    return float(np.mean(np.log(np.asarray(times_s) / mean_s))) if times_s else 0.0
