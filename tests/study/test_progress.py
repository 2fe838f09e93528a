"""The participant flow's state machine on the database (SQLite and PostgreSQL): a walk
through a shortened plan, resume at the exact step, double submits (one after the
other and at once), steps out of turn, bad answers, interrupted trials, the end of
the plan, and blind views and refusals for every preset."""

import json
import math
import threading

import pytest
from sqlmodel import Session, func, select

import controllers
from scenes.registry import make_task
from study.errors import AnswerError, StepError
from study.metrics import TrialMetrics
from study.participants.enrolment import create_study, withdraw
from study.participants.progress import (
    ParticipantClosedError,
    TrialError,
    UnknownParticipantError,
    complete_step,
    current_step,
    finish_trial,
    interrupt_running,
    participant_by_token,
    participant_plan,
    running_trial,
    start_trial,
    view,
)
from study.protocol.presets import PRESET_NAMES, Preset, load_preset
from study.protocol.questionnaires import LIKERT_ITEMS, TLX_SUBSCALES
from study.storage.tables import Ranking, Response, Trial, TrialEvent
from tests.lab import LAB_CONTACT

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

SYSTEMS = ("png", "cartesian")
SPELLED_OUT = ("point and go", "point-and-go", "state-conditioned")
REAL_NAMES = (*controllers.SYSTEM_NAMES, *SPELLED_OUT)
"""Every real system name, short and spelled out: none may appear in what a participant is shown."""

SHORT = Preset.from_protocol(
    {
        **load_preset("paper-user-study").protocol(),
        "name": "short-walk",
        "version": "test-1",
        "systems": [{"name": name, "modes": ["translation", "rotation"]} for name in SYSTEMS],
        "tasks": [{"scene": "banana"}],
        "practice_trials": 1,
        "recorded_trials": 1,
        "questionnaires_per_block": ["tlx", "likert"],
        "final": "ranking",
    }
)
"""One task, two systems, one practice and one recorded trial each, both questionnaires, a ranking."""

TLX = {subscale.key: 50 for subscale in TLX_SUBSCALES}
LIKERT = {item.key: 4 for item in LIKERT_ITEMS}
METRICS = TrialMetrics(
    completion_time_s=12.5,
    mode_switches=3,
    pauses=2,
    path_length_m=0.75,
    time_in_mode_s={"translation": 9.0, "rotation": 3.5},
    success=True,
)


def describe(task, options):
    return make_task(task, **options).trial_instruction()


@pytest.fixture
def session(engine):
    with Session(engine) as session:
        yield session


@pytest.fixture
def participant(session):
    _, (participant,) = create_study(session, SHORT, 1, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=2024)
    return participant


def count(session, table, **where):
    query = select(func.count()).select_from(table)
    for column, value in where.items():
        query = query.where(getattr(table, column) == value)
    return session.exec(query).one()


def body_for(session, participant, step):
    """A valid submit for ``step``: the first label first in a ranking."""
    labels = view(session, participant)["labels"]
    return {
        "consent": {"consent": True},
        "about_you": {"age": 30, "handedness": "left"},
        "joystick": {"mapping": {"deadZone": 0.15}, "dead_zone": 0.15},
        "tlx": TLX,
        "likert": LIKERT,
        "ranking": {"order": labels[::-1]},
        "preference": {"choice": labels[0]},
    }.get(step.kind, {})


def do_step(session, participant):
    """Complete the current step as a participant would; returns the new view."""
    step = current_step(session, participant)
    if step.kind == "trial":
        trial = start_trial(session, participant, step.key)
        finish_trial(session, trial.id, "success", METRICS, ticks=1251)
        return view(session, participant)
    if step.kind == "tutorial":
        start_trial(session, participant, step.key)
    return complete_step(session, participant, step.key, body_for(session, participant, step))


def walk_to(session, participant, key):
    while current_step(session, participant).key != key:
        do_step(session, participant)


def test_a_whole_shortened_plan_walks_to_the_finish_and_stores_everything(session, participant):
    steps = participant_plan(session, participant)
    assert [step.key for step in steps] == [
        "welcome", "consent", "about-you", "joystick",
        "b1-tutorial", "b1-practice-1", "b1-trial-1", "b1-tlx", "b1-likert",
        "b2-tutorial", "b2-practice-1", "b2-trial-1", "b2-tlx", "b2-likert",
        "ranking", "finish",
    ]  # fmt: skip
    for number, step in enumerate(steps[:-1], start=1):
        shown = view(session, participant)
        assert (shown["number"], shown["step"]["key"]) == (number, step.key)
        do_step(session, participant)
    final = view(session, participant)
    assert (final["status"], final["step"]["kind"], final["number"], final["total"]) == (
        "finished",
        "finish",
        16,
        16,
    )
    session.refresh(participant)
    assert participant.finished_at is not None
    assert participant.consented_at is not None
    assert (participant.age, participant.handedness, participant.dead_zone) == (30, "left", 0.15)
    assert participant.mapping == {"deadZone": 0.15}

    first, second = participant.system_order
    responses = session.exec(select(Response).order_by(Response.id)).all()
    assert [(r.step_key, r.instrument, r.system, r.block, r.task) for r in responses] == [
        ("about-you", "demographics", None, None, None),
        ("b1-tlx", "tlx", first, 1, "banana"),
        ("b1-likert", "likert", first, 1, "banana"),
        ("b2-tlx", "tlx", second, 2, "banana"),
        ("b2-likert", "likert", second, 2, "banana"),
    ]
    assert responses[1].answers == TLX
    assert responses[2].answers == LIKERT
    assert all(r.preset_version == "test-1" for r in responses)
    (ranking,) = session.exec(select(Ranking)).all()
    assert (ranking.kind, ranking.systems) == ("ranking", [second, first])  # "System B" was ranked first

    trials = session.exec(select(Trial).order_by(Trial.id)).all()
    assert [(t.step_key, t.kind, t.system, t.task, t.outcome) for t in trials] == [
        ("b1-tutorial", "free", first, "practice", "abandoned"),
        ("b1-practice-1", "practice", first, "banana", "success"),
        ("b1-trial-1", "recorded", first, "banana", "success"),
        ("b2-tutorial", "free", second, "practice", "abandoned"),
        ("b2-practice-1", "practice", second, "banana", "success"),
        ("b2-trial-1", "recorded", second, "banana", "success"),
    ]
    recorded = trials[2]
    assert (recorded.completion_time_s, recorded.mode_switches, recorded.pauses) == (12.5, 3, 2)
    assert (recorded.path_length_m, recorded.ticks) == (0.75, 1251)
    assert recorded.time_in_mode_s == {"translation": 9.0, "rotation": 3.5}
    assert recorded.pause_threshold_s == SHORT.settings.pause_threshold_s
    assert all(t.ended_at is not None and t.ended_at >= t.started_at for t in trials)


def test_reopening_the_link_in_a_new_session_returns_the_exact_step(engine, session, participant):
    walk_to(session, participant, "b1-trial-1")
    token, before = participant.token, view(session, participant)
    with Session(engine) as reopened:
        again = participant_by_token(reopened, token)
        assert current_step(reopened, again).key == "b1-trial-1"
        assert view(reopened, again) == before


def test_a_double_submit_stores_one_response_and_returns_the_current_view(session, participant):
    walk_to(session, participant, "b1-tlx")
    first = complete_step(session, participant, "b1-tlx", TLX)
    second = complete_step(session, participant, "b1-tlx", {**TLX, "mental": 95})
    assert first == second
    assert second["step"]["key"] == "b1-likert"
    (response,) = session.exec(select(Response).where(Response.step_key == "b1-tlx")).all()
    assert response.answers["mental"] == 50


def at_once(engine, token, *actions):
    """Run each ``action(session, participant)`` in a thread and a database session of
    its own, released together; their results, in order."""
    barrier = threading.Barrier(len(actions))
    results, errors = [None] * len(actions), []

    def run(number, action):
        try:
            with Session(engine) as own:
                mine = participant_by_token(own, token)
                barrier.wait()
                results[number] = action(own, mine)
        except BaseException as error:
            errors.append(error)

    threads = [threading.Thread(target=run, args=pair) for pair in enumerate(actions)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    return results


def test_two_submits_at_once_from_two_sessions_store_one_response(engine, session, participant):
    walk_to(session, participant, "b1-tlx")
    views = at_once(
        engine,
        participant.token,
        lambda own, mine: complete_step(own, mine, "b1-tlx", {**TLX, "mental": 10}),
        lambda own, mine: complete_step(own, mine, "b1-tlx", {**TLX, "mental": 90}),
    )
    assert [v["step"]["key"] for v in views] == ["b1-likert", "b1-likert"]
    assert count(session, Response, step_key="b1-tlx") == 1
    session.refresh(participant)
    assert current_step(session, participant).key == "b1-likert"


def test_two_starts_at_once_open_one_trial(engine, session, participant):
    walk_to(session, participant, "b1-practice-1")
    started = at_once(
        engine,
        participant.token,
        *[lambda own, mine: start_trial(own, mine, "b1-practice-1").id] * 2,
    )
    assert started[0] == started[1]
    assert count(session, Trial, step_key="b1-practice-1") == 1


def test_answers_for_a_step_not_yet_reached_are_refused_and_store_nothing(session, participant):
    walk_to(session, participant, "about-you")
    seen = participant.last_seen_at
    with pytest.raises(StepError, match="current step is 'about-you'"):
        complete_step(session, participant, "b1-tlx", TLX)
    with pytest.raises(StepError, match="current step is 'about-you'"):
        complete_step(session, participant, "no-such-step", {})
    session.refresh(participant)
    assert (participant.step, participant.last_seen_at) == (2, seen)
    assert count(session, Response) == 0


@pytest.mark.parametrize(
    ("key", "body", "item"),
    [
        ("consent", {"consent": False}, "consent"),
        ("consent", {"consent": "yes"}, "consent"),
        ("consent", {"consent": True, "name": "Ada"}, "name"),
        ("welcome", {"ok": True}, "ok"),
        ("about-you", {"age": 7}, "age"),
        ("joystick", {"dead_zone": 1.5}, "dead_zone"),
        ("joystick", {"mapping": [0, 1]}, "mapping"),
        ("b1-tlx", {**TLX, "mental": 52}, "mental"),
        ("b1-likert", {**LIKERT, "undo": 8}, "undo"),
        ("ranking", {"order": ["System A", "System A"]}, "order"),
        ("ranking", {"order": ["System A", "System B"], "extra": 1}, "extra"),
    ],
)
def test_bad_answers_change_nothing(session, participant, key, body, item):
    walk_to(session, participant, key)
    before, responses = view(session, participant), count(session, Response)
    with pytest.raises(AnswerError) as refused:
        complete_step(session, participant, key, body)
    assert refused.value.item == item
    session.refresh(participant)
    assert view(session, participant) == before
    assert count(session, Response) == responses
    assert count(session, Ranking) == 0
    assert (participant.consented_at is None) == (key in ("welcome", "consent"))


def test_a_trial_step_is_completed_by_its_trial_not_by_a_submit(session, participant):
    walk_to(session, participant, "b1-practice-1")
    with pytest.raises(StepError, match="done when its trial ends"):
        complete_step(session, participant, "b1-practice-1", {})
    assert current_step(session, participant).key == "b1-practice-1"


def test_a_trial_starts_only_at_its_own_current_step(session, participant):
    walk_to(session, participant, "joystick")
    with pytest.raises(StepError, match="current step is 'joystick'"):
        start_trial(session, participant, "b1-practice-1")
    with pytest.raises(TrialError, match="has no trial"):
        start_trial(session, participant, "joystick")
    assert count(session, Trial) == 0


def test_starting_a_running_trial_again_returns_it(session, participant):
    walk_to(session, participant, "b1-practice-1")
    trial = start_trial(session, participant, "b1-practice-1")
    assert start_trial(session, participant, "b1-practice-1").id == trial.id
    assert count(session, Trial) == 2  # the tutorial's free practice, then this one


def test_an_interrupted_trial_runs_again_as_attempt_two_of_the_same_step(session, participant):
    walk_to(session, participant, "b1-trial-1")
    first = start_trial(session, participant, "b1-trial-1")
    finish_trial(session, first.id, "interrupted", reason="the page went away")
    assert current_step(session, participant).key == "b1-trial-1"
    assert view(session, participant)["trial"] == {
        "id": first.id,
        "kind": "recorded",
        "outcome": "interrupted",
        "attempt": 1,
    }
    second = start_trial(session, participant, "b1-trial-1")
    assert (second.step_key, second.attempt, second.index) == ("b1-trial-1", 2, 1)
    assert second.seed != first.seed
    event = session.exec(select(TrialEvent).where(TrialEvent.trial_id == first.id)).one()
    assert (event.kind, event.detail) == ("interrupted", {"reason": "the page went away"})
    finish_trial(session, second.id, "timeout", METRICS)
    assert current_step(session, participant).key == "b1-tlx"


def test_a_server_restart_interrupts_every_running_trial(engine, session, participant):
    walk_to(session, participant, "b1-practice-1")
    trial = start_trial(session, participant, "b1-practice-1")
    with Session(engine) as restarted:
        assert interrupt_running(restarted, "the server restarted") == 1
        assert interrupt_running(restarted, "the server restarted") == 0
    session.refresh(trial)
    assert (trial.outcome, trial.outcome_reason) == ("interrupted", "the server restarted")
    assert running_trial(session, participant) is None
    assert start_trial(session, participant, "b1-practice-1").attempt == 2


def test_the_first_end_of_a_trial_wins(session, participant):
    walk_to(session, participant, "b1-practice-1")
    trial = start_trial(session, participant, "b1-practice-1")
    finish_trial(session, trial.id, "interrupted", reason="reaped")
    ended = finish_trial(session, trial.id, "success", METRICS)
    assert (ended.outcome, ended.completion_time_s) == ("interrupted", None)
    assert current_step(session, participant).key == "b1-practice-1"


def test_finish_trial_refuses_an_unknown_trial_or_outcome(session, participant):
    with pytest.raises(TrialError, match="no trial has id 999"):
        finish_trial(session, 999, "success")
    walk_to(session, participant, "b1-practice-1")
    trial = start_trial(session, participant, "b1-practice-1")
    with pytest.raises(TrialError, match="success, timeout"):
        finish_trial(session, trial.id, "won")
    session.refresh(trial)
    assert trial.outcome == "running"


def test_continuing_a_tutorial_abandons_its_free_practice(session, participant):
    walk_to(session, participant, "b1-tutorial")
    free = start_trial(session, participant, "b1-tutorial")
    assert (free.kind, free.task, free.settings["time_limit_s"]) == ("free", "practice", None)
    finish_trial(session, free.id, "success", METRICS)  # a free trial's end moves nothing on
    assert current_step(session, participant).key == "b1-tutorial"
    again = start_trial(session, participant, "b1-tutorial")
    assert (again.attempt, again.index) == (2, 2)
    complete_step(session, participant, "b1-tutorial", {})
    session.refresh(again)
    assert again.outcome == "abandoned"
    assert current_step(session, participant).key == "b1-practice-1"


def test_after_the_last_step_nothing_changes(session, participant):
    walk_to(session, participant, "finish")
    done = view(session, participant)
    assert done["status"] == "finished"
    assert complete_step(session, participant, "finish", {}) == done
    assert complete_step(session, participant, "b2-likert", LIKERT) == done
    with pytest.raises(TrialError):
        start_trial(session, participant, "finish")
    assert count(session, Response, step_key="b2-likert") == 1


def test_a_withdrawn_participants_link_changes_nothing(session, participant):
    walk_to(session, participant, "b1-practice-1")
    withdraw(session, participant)
    with pytest.raises(ParticipantClosedError, match="withdrawn"):
        start_trial(session, participant, "b1-practice-1")
    with pytest.raises(ParticipantClosedError):
        complete_step(session, participant, "welcome", {})
    assert view(session, participant)["status"] == "withdrawn"


def test_an_unknown_token_is_refused(session, participant):
    with pytest.raises(UnknownParticipantError, match="not valid"):
        participant_by_token(session, participant.token + "x")


def test_a_trial_carries_the_settings_it_runs_with_and_a_seed_fixed_by_the_study(engine, session):
    _, (one, two) = create_study(session, SHORT, 2, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=5)
    _, (same,) = create_study(session, SHORT, 1, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=5)
    one.speed_scale = 0.5
    session.add(one)
    session.commit()
    trials = []
    for who in (one, two, same):
        walk_to(session, who, "b1-practice-1")
        trials.append(start_trial(session, who, "b1-practice-1"))
    settings = SHORT.settings
    assert trials[0].settings == {
        "alpha_rad": math.radians(settings.alpha_deg),
        "linear_speed_m_s": settings.linear_speed_m_s * 0.5,
        "angular_speed_rad_s": settings.angular_speed_rad_s * 0.5,
        "dead_zone": 0.15,
        "speed_scale": 0.5,
        "start_noise": settings.start_noise,
        "time_limit_s": settings.trial_time_limit_s,
        "pause_threshold_s": settings.pause_threshold_s,
        "guide_arrows": False,  # every system's view the same: no guide arrows in a study trial
    }
    assert trials[0].seed != trials[1].seed  # P01 and P02
    assert trials[0].seed == trials[2].seed  # P01 of a study with the same seed
    assert all(0 <= trial.seed < 2**63 for trial in trials)


def refusals(session, participant):
    """What a participant is told when they act out of turn or send a bad body at their current step."""
    step = current_step(session, participant)
    told = []
    for action in (
        lambda: complete_step(session, participant, "no-such-step", {}),
        lambda: complete_step(session, participant, step.key, {"bogus": 1}),
        lambda: complete_step(session, participant, step.key, ["not", "an", "object"]),
        lambda: start_trial(session, participant, step.key),
        lambda: start_trial(session, participant, "no-such-step"),
    ):
        try:
            action()
        except (StepError, AnswerError, TrialError) as error:
            told.append(str(error))
    return told


@pytest.mark.parametrize("preset", ["short-walk", *PRESET_NAMES])
def test_every_view_and_every_refusal_of_a_walk_is_blind(session, preset):
    protocol = SHORT if preset == "short-walk" else load_preset(preset)
    _, (participant,) = create_study(
        session, protocol, 1, contact=LAB_CONTACT, known_systems=controllers.SYSTEM_NAMES, seed=7
    )
    shown = []
    while True:
        shown.append(json.dumps(view(session, participant, describe)))
        step = current_step(session, participant)
        if step.kind == "finish":
            break
        if step.kind in ("trial", "tutorial"):
            start_trial(session, participant, step.key)
            shown.append(json.dumps(view(session, participant, describe)))
        shown += refusals(session, participant)
        do_step(session, participant)
    text = "\n".join(shown)
    for name in REAL_NAMES:
        assert name not in text.lower()
    assert "System A" in text
    assert "System B" in text
    assert all(json.loads(one)["step"]["instruction"] for one in shown if '"trial_kind": "recorded"' in one)


def test_a_body_that_is_not_an_object_is_refused(session, participant):
    with pytest.raises(AnswerError, match="JSON object") as refused:
        complete_step(session, participant, "welcome", ["ok"])
    assert refused.value.item == "body"
    assert current_step(session, participant).key == "welcome"


@pytest.mark.parametrize("ticks", [-1, 2.5, "12", True])
def test_a_tick_count_that_is_not_a_whole_number_ends_nothing(session, participant, ticks):
    walk_to(session, participant, "b1-practice-1")
    trial = start_trial(session, participant, "b1-practice-1")
    with pytest.raises(TrialError, match="whole number"):
        finish_trial(session, trial.id, "success", METRICS, ticks=ticks)
    session.refresh(trial)
    assert (trial.outcome, trial.ticks) == ("running", None)
    assert current_step(session, participant).key == "b1-practice-1"


@pytest.mark.parametrize("outcome", ["abandoned", "invalidated"])
def test_a_trial_that_ends_without_success_or_timeout_runs_again(session, participant, outcome):
    walk_to(session, participant, "b1-trial-1")
    first = start_trial(session, participant, "b1-trial-1")
    finish_trial(session, first.id, outcome, reason="the experimenter's decision")
    assert current_step(session, participant).key == "b1-trial-1"
    assert start_trial(session, participant, "b1-trial-1").attempt == 2
