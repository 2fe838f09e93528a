"""The questionnaires: NASA-TLX, the paper's five Likert items, the final ranking or
preference, and the optional demographics; with validators that require every
answer and name the item and its valid values when one is not valid
(shared/reference/study-instruments.md).

Ratings are whole numbers: a JSON number with a fraction that is not a mark, a
string or a yes/no is refused, never rounded or converted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from study.errors import AnswerError


@dataclass(frozen=True)
class TlxSubscale:
    """A NASA-TLX subscale: rated 0 (``low``) to 100 (``high``) in steps of 5."""

    key: str
    title: str
    low: str
    high: str
    question: str


TLX_SUBSCALES: tuple[TlxSubscale, ...] = (
    TlxSubscale("mental", "Mental Demand", "Very Low", "Very High", "How mentally demanding was the task?"),
    TlxSubscale(
        "physical", "Physical Demand", "Very Low", "Very High", "How physically demanding was the task?"
    ),
    TlxSubscale(
        "temporal",
        "Temporal Demand",
        "Very Low",
        "Very High",
        "How hurried or rushed was the pace of the task?",
    ),
    TlxSubscale(
        "performance",
        "Performance",
        "Perfect",
        "Failure",
        "How successful were you in accomplishing what you were asked to do?",
    ),
    TlxSubscale(
        "effort",
        "Effort",
        "Very Low",
        "Very High",
        "How hard did you have to work to accomplish your level of performance?",
    ),
    TlxSubscale(
        "frustration",
        "Frustration",
        "Very Low",
        "Very High",
        "How insecure, discouraged, irritated, stressed, and annoyed were you?",
    ),
)
"""The six subscales, with the NASA instrument's titles, endpoints and questions.
Performance runs from perfect (0) to failure (100): it already points the
workload way and is not reverse-scored."""

TLX_MARKS = range(0, 101, 5)
"""The 21 marks of a TLX scale: a slider between marks would change results."""


@dataclass(frozen=True)
class LikertItem:
    """A 7-point item: 1 (``low``, least favourable) to 7 (``high``, most favourable)."""

    key: str
    title: str
    question: str
    low: str
    high: str


LIKERT_ITEMS: tuple[LikertItem, ...] = (
    LikertItem(
        "control",
        "Control",
        "How in control of the system did you feel?",
        "Not at all in control",
        "Fully in control",
    ),
    LikertItem(
        "intuitive", "Intuitive", "How intuitive was the system to use?", "Not intuitive", "Very intuitive"
    ),
    LikertItem("undo", "Undo", "How easy was it to undo mistakes in the system?", "Very hard", "Very easy"),
    LikertItem(
        "precise", "Precise", "How precise were commands in the system?", "Not precise", "Very precise"
    ),
    LikertItem(
        "prefer", "Prefer", "Do you prefer to use this system for this task?", "Not at all", "Very much"
    ),
)
"""The paper's five items and questions; the paper gives no anchor words, so the
endpoints here only say which end is least (1) and most (7) favourable."""

LIKERT_POINTS = range(1, 8)


def _whole_number(value: object) -> int | None:
    """``value`` as an int if it is a JSON number with a whole value (55 or 55.0), else None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    if isinstance(value, float):
        return int(value) if math.isfinite(value) and value.is_integer() else None
    return value


def _rating(item: str, title: str, value: object, marks: range, valid: str) -> int:
    number = _whole_number(value)
    if number is None or number not in marks:
        raise AnswerError(item, f"{title}: not a valid answer", valid)
    return number


def _ratings(answers: object, titles: Mapping[str, str], marks: range, valid: str) -> dict[str, int]:
    """Every key of ``titles`` rated, no other key."""
    if not isinstance(answers, Mapping):
        raise AnswerError("answers", "not a set of answers", f"one answer for each of {', '.join(titles)}")
    unknown = [str(key) for key in answers if key not in titles]
    if unknown:
        raise AnswerError(", ".join(unknown), "not a question of this questionnaire", ", ".join(titles))
    missing = [key for key in titles if answers.get(key) is None]
    if missing:
        names = ", ".join(titles[key] for key in missing)
        raise AnswerError(", ".join(missing), f"{names}: no answer (every question needs one)", valid)
    return {key: _rating(key, title, answers[key], marks, valid) for key, title in titles.items()}


TLX_VALID = "one of the 21 marks 0, 5, 10, …, 100"
LIKERT_VALID = "a whole number from 1 to 7"


def validate_tlx(answers: Mapping[str, Any]) -> dict[str, int]:
    """The six TLX ratings, each one of :data:`TLX_MARKS`."""
    return _ratings(answers, {s.key: s.title for s in TLX_SUBSCALES}, TLX_MARKS, TLX_VALID)


def validate_likert(answers: Mapping[str, Any]) -> dict[str, int]:
    """The five Likert ratings, each one of :data:`LIKERT_POINTS`."""
    return _ratings(answers, {i.key: i.title for i in LIKERT_ITEMS}, LIKERT_POINTS, LIKERT_VALID)


def raw_tlx(ratings: Mapping[str, Any]) -> float:
    """Raw TLX (RTLX): the mean of the six ratings, 0-100 (higher: more workload)."""
    valid = validate_tlx(ratings)
    return sum(valid.values()) / len(valid)


def validate_ranking(labels: object, offered: Sequence[str]) -> list[str]:
    """``labels`` as a ranking of the ``offered`` labels, best first: each exactly once."""
    valid = f"each of {', '.join(offered)} exactly once, best first"
    if isinstance(labels, str) or not isinstance(labels, Sequence):
        raise AnswerError("order", "not a list of systems", valid)
    if any(not isinstance(label, str) for label in labels):
        raise AnswerError("order", "holds something that is not a system's name", valid)
    if sorted(labels) != sorted(offered):
        raise AnswerError("order", "not an order of the systems you used", valid)
    return list(labels)


def validate_preference(choice: object, offered: Sequence[str]) -> str:
    """``choice`` as the one preferred of the ``offered`` labels."""
    if not isinstance(choice, str) or choice not in offered:
        raise AnswerError("choice", "not one of the systems you used", f"one of {', '.join(offered)}")
    return choice


@dataclass(frozen=True)
class DemographicQuestion:
    """An optional question about the participant; ``choices`` is None for free answers."""

    key: str
    question: str
    choices: tuple[str, ...] | None


PREFER_NOT_TO_SAY = "prefer not to say"
AGES = range(18, 121)
"""Ages a participant may give [years]: adults only (the consent is the participant's own)."""
GENDER_MAX_CHARS = 64
"""The longest gender answer [characters], on one line."""
HANDEDNESS = ("left", "right", "both", PREFER_NOT_TO_SAY)
EXPERIENCE = ("none", "a little", "some", "a lot")

DEMOGRAPHICS: tuple[DemographicQuestion, ...] = (
    DemographicQuestion("age", "Your age in years", None),
    DemographicQuestion("gender", "Your gender, in your own words", None),
    DemographicQuestion("handedness", "Which hand do you use most?", HANDEDNESS),
    DemographicQuestion("robot_experience", "How much have you used robot arms before?", EXPERIENCE),
    DemographicQuestion(
        "joystick_experience", "How much have you used joysticks or gamepads before?", EXPERIENCE
    ),
)
"""Every one may be left unanswered (None or an empty string)."""


def _age(value: object) -> int:
    years = _whole_number(value)
    if years is None or years not in AGES:
        valid = f"a whole number of years from {AGES.start} to {AGES.stop - 1}, or no answer"
        raise AnswerError("age", "not a valid age", valid)
    return years


def _gender(value: object) -> str:
    valid = f"up to {GENDER_MAX_CHARS} characters on one line, {PREFER_NOT_TO_SAY!r}, or no answer"
    if not isinstance(value, str):
        raise AnswerError("gender", "not text", valid)
    text = value.strip()
    if len(text) > GENDER_MAX_CHARS:
        raise AnswerError("gender", f"{len(text)} characters is too long", valid)
    if not text.isprintable():
        raise AnswerError("gender", "holds a line break or a control character", valid)
    return text


def _choice(key: str, choices: tuple[str, ...], value: object) -> str:
    if value not in choices:
        raise AnswerError(key, "not one of the choices", f"one of {', '.join(choices)}, or no answer")
    return str(value)


def validate_demographics(answers: Mapping[str, Any]) -> dict[str, int | str | None]:
    """Every demographic field, None where unanswered; an unknown field is refused."""
    questions = {question.key: question for question in DEMOGRAPHICS}
    if not isinstance(answers, Mapping):
        raise AnswerError("answers", "not a set of answers", f"any of {', '.join(questions)}")
    unknown = [str(key) for key in answers if key not in questions]
    if unknown:
        raise AnswerError(", ".join(unknown), "not a question about you", f"any of {', '.join(questions)}")
    result: dict[str, int | str | None] = {}
    for key, question in questions.items():
        value = answers.get(key)
        if value is None or (isinstance(value, str) and not value.strip()):
            result[key] = None
        elif key == "age":
            result[key] = _age(value)
        elif question.choices is None:
            result[key] = _gender(value)
        else:
            result[key] = _choice(key, question.choices, value)
    return result
