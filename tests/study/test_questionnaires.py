"""The questionnaires against the reference's instruments, and their validators' refusals."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from study.errors import AnswerError, StudyError
from study.protocol.questionnaires import (
    DEMOGRAPHICS,
    EXPERIENCE,
    HANDEDNESS,
    LIKERT_ITEMS,
    LIKERT_POINTS,
    TLX_MARKS,
    TLX_SUBSCALES,
    raw_tlx,
    validate_demographics,
    validate_likert,
    validate_preference,
    validate_ranking,
    validate_tlx,
)

REFERENCE_TLX = {
    "Mental Demand": ("Very Low", "Very High", "How mentally demanding was the task?"),
    "Physical Demand": ("Very Low", "Very High", "How physically demanding was the task?"),
    "Temporal Demand": ("Very Low", "Very High", "How hurried or rushed was the pace of the task?"),
    "Performance": (
        "Perfect",
        "Failure",
        "How successful were you in accomplishing what you were asked to do?",
    ),
    "Effort": (
        "Very Low",
        "Very High",
        "How hard did you have to work to accomplish your level of performance?",
    ),
    "Frustration": (
        "Very Low",
        "Very High",
        "How insecure, discouraged, irritated, stressed, and annoyed were you?",
    ),
}
PAPER_LIKERT = {
    "Control": "How in control of the system did you feel?",
    "Intuitive": "How intuitive was the system to use?",
    "Undo": "How easy was it to undo mistakes in the system?",
    "Precise": "How precise were commands in the system?",
    "Prefer": "Do you prefer to use this system for this task?",
}
TLX_KEYS = [s.key for s in TLX_SUBSCALES]
LIKERT_KEYS = [i.key for i in LIKERT_ITEMS]


def tlx(**changes):
    return {key: 50 for key in TLX_KEYS} | changes


def likert(**changes):
    return {key: 4 for key in LIKERT_KEYS} | changes


def test_the_tlx_has_the_six_subscales_of_the_instrument():
    assert {s.title: (s.low, s.high, s.question) for s in TLX_SUBSCALES} == REFERENCE_TLX
    assert len(set(TLX_KEYS)) == 6


def test_a_tlx_scale_has_21_marks_from_0_to_100_in_steps_of_5():
    assert list(TLX_MARKS) == [5 * i for i in range(21)]


def test_the_likert_items_are_the_papers_on_seven_points():
    assert {i.title: i.question for i in LIKERT_ITEMS} == PAPER_LIKERT
    assert list(LIKERT_POINTS) == [1, 2, 3, 4, 5, 6, 7]


@given(st.lists(st.sampled_from(list(TLX_MARKS)), min_size=6, max_size=6))
def test_raw_tlx_is_the_mean_of_the_six_ratings_and_performance_is_not_reversed(marks):
    ratings = dict(zip(TLX_KEYS, marks, strict=True))
    assert raw_tlx(ratings) == pytest.approx(sum(marks) / 6)
    worse = ratings | {"performance": 100}
    assert raw_tlx(worse) >= raw_tlx(ratings)


def test_every_mark_is_accepted_and_stored_as_an_int():
    for mark in TLX_MARKS:
        stored = validate_tlx(tlx(effort=mark))
        assert stored["effort"] == mark
        assert type(stored["effort"]) is int
    assert validate_tlx(tlx(mental=55.0))["mental"] == 55


NOT_MARKS = [52, 52.5, 55.5, -5, 105, True, False, "50", None, [50], math.nan, math.inf]
NOT_POINTS = [0, 8, 3.5, True, "4", None, -1]


@pytest.mark.parametrize(
    ("questionnaire", "value"), [("tlx", v) for v in NOT_MARKS] + [("likert", v) for v in NOT_POINTS]
)
def test_a_rating_that_is_not_on_the_scale_is_refused_naming_the_item(questionnaire, value):
    validate, answers, key, title, valid = {
        "tlx": (validate_tlx, tlx, "temporal", "Temporal Demand", "0, 5, 10"),
        "likert": (validate_likert, likert, "precise", "Precise", "1 to 7"),
    }[questionnaire]
    with pytest.raises(AnswerError) as raised:
        validate(answers(**{key: value}))
    assert raised.value.item == key
    assert title in str(raised.value)
    assert valid in raised.value.valid


def test_every_tlx_subscale_needs_an_answer():
    answers = tlx()
    del answers["frustration"], answers["physical"]
    with pytest.raises(AnswerError, match="no answer") as raised:
        validate_tlx(answers)
    assert "Frustration" in str(raised.value)
    assert "Physical Demand" in str(raised.value)
    with pytest.raises(AnswerError):
        validate_tlx({})


def test_an_unknown_tlx_key_is_refused_listing_the_subscales():
    with pytest.raises(AnswerError) as raised:
        validate_tlx(tlx(boredom=50))
    assert raised.value.item == "boredom"
    assert all(key in raised.value.valid for key in TLX_KEYS)


def test_answers_that_are_not_a_mapping_are_refused():
    for answers in ([50] * 6, "50", None):
        with pytest.raises(StudyError):
            validate_tlx(answers)


def test_every_likert_point_is_accepted():
    for point in LIKERT_POINTS:
        assert validate_likert(likert(undo=point))["undo"] == point
    assert validate_likert(likert(prefer=7.0))["prefer"] == 7


def test_every_likert_item_needs_an_answer_and_no_other_key_is_taken():
    with pytest.raises(AnswerError, match="no answer"):
        validate_likert({key: 4 for key in LIKERT_KEYS[1:]})
    with pytest.raises(AnswerError, match="mental"):
        validate_likert(likert(mental=4))


OFFERED = ["System A", "System B", "System C"]


@given(st.permutations(OFFERED))
def test_any_order_of_the_offered_systems_is_a_ranking(order):
    assert validate_ranking(order, OFFERED) == order


@pytest.mark.parametrize(
    "order",
    [
        ["System A", "System B"],
        ["System A", "System B", "System B"],
        ["System A", "System B", "System C", "System D"],
        ["System A", "System B", "png"],
        "System A",
        None,
        ["System A", "System B", 3],
        {"System A": 1},
    ],
)
def test_a_ranking_that_is_not_an_order_of_the_offered_systems_is_refused(order):
    with pytest.raises(AnswerError) as raised:
        validate_ranking(order, OFFERED)
    assert raised.value.item == "order"
    assert all(label in raised.value.valid for label in OFFERED)


def test_a_preference_is_one_of_the_offered_systems():
    assert validate_preference("System B", OFFERED[:2]) == "System B"
    for choice in ("System C", "system b", ["System A"], None, 1):
        with pytest.raises(AnswerError) as raised:
            validate_preference(choice, OFFERED[:2])
        assert raised.value.item == "choice"
        assert "System A, System B" in raised.value.valid


DEMOGRAPHIC_KEYS = {"age", "gender", "handedness", "robot_experience", "joystick_experience"}


def test_demographics_are_all_optional():
    assert {q.key for q in DEMOGRAPHICS} == DEMOGRAPHIC_KEYS
    assert validate_demographics({}) == dict.fromkeys(DEMOGRAPHIC_KEYS)
    assert validate_demographics(dict.fromkeys(DEMOGRAPHIC_KEYS, "")) == dict.fromkeys(DEMOGRAPHIC_KEYS)


def test_full_demographics_are_kept():
    answers = {
        "age": 27,
        "gender": "  non-binary ",
        "handedness": "left",
        "robot_experience": "none",
        "joystick_experience": "a lot",
    }
    assert validate_demographics(answers) == answers | {"gender": "non-binary"}
    assert validate_demographics({"gender": "prefer not to say"})["gender"] == "prefer not to say"
    assert validate_demographics({"age": 18.0})["age"] == 18
    assert validate_demographics({"gender": "x" * 64})["gender"] == "x" * 64


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("age", 17),
        ("age", 121),
        ("age", 30.5),
        ("age", "30"),
        ("age", True),
        ("gender", "x" * 65),
        ("gender", "line\nbreak"),
        ("gender", "tab\there"),
        ("gender", 3),
        ("handedness", "ambidextrous"),
        ("robot_experience", "lots"),
        ("joystick_experience", 2),
        ("shoe_size", 42),
    ],
)
def test_a_demographic_answer_out_of_its_range_is_refused_naming_the_field(key, value):
    with pytest.raises(AnswerError) as raised:
        validate_demographics({key: value})
    assert raised.value.item == key
    assert "no answer" in raised.value.valid or "any of" in raised.value.valid


def test_the_fixed_scales_are_the_ones_offered():
    assert set(HANDEDNESS) == {"left", "right", "both", "prefer not to say"}
    assert EXPERIENCE == ("none", "a little", "some", "a lot")
    choices = {q.key: q.choices for q in DEMOGRAPHICS}
    assert choices["handedness"] == HANDEDNESS
    assert choices["robot_experience"] == choices["joystick_experience"] == EXPERIENCE
    assert choices["age"] is None
    assert choices["gender"] is None
