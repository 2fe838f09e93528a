"""The experimenter's actions on studies and participants (study.participants: settings,
closing, adding, input settings, leaving, deleting data, notes, invalidating a trial
and running its step again), each with its refusals. A refused action changes
nothing; a done one writes its audit entry in its own transaction (both or neither).
SQLite and PostgreSQL."""

from __future__ import annotations

import math

import pytest
from sqlmodel import col, func, select

from controllers import SYSTEM_NAMES
from study.accounts import audit
from study.errors import StepError
from study.participants import closing, input_settings, notes, study_settings
from study.participants.actions import ActionError
from study.participants.closing import close_study
from study.participants.data_deletion import delete_data
from study.participants.enrolment import (
    EnrolmentError,
    create_study,
    enrol_many,
    exclude,
    free_slots,
    withdraw,
)
from study.participants.input_settings import set_input_settings
from study.participants.invalidation import invalidate_trial
from study.participants.notes import add_note, notes_of
from study.participants.progress import (
    ParticipantClosedError,
    complete_step,
    current_step,
    finish_trial,
    participant_plan,
    start_trial,
    view,
)
from study.participants.steps import MAX_DEAD_ZONE
from study.participants.study_settings import edit_settings
from study.protocol.presets import MAX_ANGULAR_SPEED_RAD_S, Preset, load_preset
from study.storage.tables import (
    AuditEntry,
    Participant,
    ParticipantNote,
    Ranking,
    Response,
    TickBatch,
    Trial,
    TrialEvent,
)
from tests.lab import LAB_CONTACT
from tests.study.test_progress import METRICS, SHORT, SYSTEMS, do_step, walk_to

ACTOR = "cli:tester"


def participants_of(session, study) -> list[Participant]:
    return list(
        session.exec(select(Participant).where(Participant.study_id == study.id).order_by(Participant.id))
    )


def entries(session, action=None) -> list[AuditEntry]:
    query = select(AuditEntry).order_by(col(AuditEntry.id))
    if action is not None:
        query = query.where(AuditEntry.action == action)
    return list(session.exec(query))


def count(session, table, **where) -> int:
    query = select(func.count()).select_from(table)
    for column, value in where.items():
        query = query.where(getattr(table, column) == value)
    return session.exec(query).one()


def failing_record(*args, **kwargs):
    raise RuntimeError("the audit log is unavailable")


# ---- study settings ----


def test_settings_change_until_the_first_participant_starts_and_are_audited(session, study):
    before = dict(study.settings)
    edit_settings(session, study, {"trial_time_limit_s": 120.0, "start_noise": False}, actor=ACTOR)
    session.refresh(study)
    assert study.settings["trial_time_limit_s"] == 120.0
    assert study.settings["start_noise"] is False
    assert {
        key: study.settings[key] for key in before if key not in ("trial_time_limit_s", "start_noise")
    } == {key: before[key] for key in before if key not in ("trial_time_limit_s", "start_noise")}
    (entry,) = entries(session, "study.settings")
    assert entry.actor == ACTOR
    assert entry.study_id == study.id
    assert entry.before == {
        "start_noise": before["start_noise"],
        "trial_time_limit_s": before["trial_time_limit_s"],
    }
    assert entry.after == {"start_noise": False, "trial_time_limit_s": 120.0}


@pytest.mark.parametrize(
    "changes",
    [
        {"trial_time_limit_s": -1.0},
        {"alpha_deg": 120.0},  # the paper's reach is 45 degrees; a preset allows at most 90
        {"angular_speed_rad_s": MAX_ANGULAR_SPEED_RAD_S * 2},
        {"linear_speed_m_s": math.inf},
        {"pause_threshold_s": "0.1"},  # strict: a number, not text
        {"start_noise": "yes"},
        {"task_order": "backwards"},
        {"time_limit": 10.0},  # not a setting
    ],
)
def test_bad_settings_are_refused_and_change_nothing(session, study, changes):
    before = dict(study.settings)
    with pytest.raises(ActionError):
        edit_settings(session, study, changes, actor=ACTOR)
    session.refresh(study)
    assert study.settings == before
    assert entries(session, "study.settings") == []


def test_settings_are_refused_once_a_participant_has_done_the_welcome(session, study):
    first, _ = participants_of(session, study)
    complete_step(session, first, "welcome", {})
    before = dict(study.settings)
    with pytest.raises(ActionError, match=r"P01 started .*first step"):
        edit_settings(session, study, {"trial_time_limit_s": 60.0}, actor=ACTOR)
    session.refresh(study)
    assert study.settings == before


def test_a_new_task_order_reorders_the_tasks_of_the_participants_not_started(session):
    paper = load_preset("paper-user-study")
    created, enrolled = create_study(
        session, paper, 8, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=11
    )
    assert all(p.task_order == list(paper.task_names) for p in enrolled)
    edit_settings(session, created, {"task_order": "shuffled"}, actor=ACTOR)
    orders = [p.task_order for p in participants_of(session, created)]
    assert all(sorted(order) == sorted(paper.task_names) for order in orders)
    assert any(order != list(paper.task_names) for order in orders)  # 8 draws of 5! orders
    assert Preset.from_protocol(created.protocol).task_order == "shuffled"
    assert created.settings["task_order"] == "shuffled"


def test_a_settings_change_whose_audit_fails_is_not_stored(session, study, monkeypatch):
    monkeypatch.setattr(study_settings, "record", failing_record)
    before = dict(study.settings)
    with pytest.raises(RuntimeError):
        edit_settings(session, study, {"trial_time_limit_s": 60.0}, actor=ACTOR)
    session.refresh(study)
    assert study.settings == before


# ---- closing ----


def test_a_closed_study_enrols_nobody_and_its_links_say_it_is_closed(session, study):
    first, second = participants_of(session, study)
    walk_to(session, first, "b1-practice-1")
    running = start_trial(session, first, "b1-practice-1")
    close_study(session, study, actor=ACTOR)
    session.refresh(study)
    session.refresh(running)
    assert study.closed_at is not None
    assert running.outcome == "abandoned"
    assert running.outcome_reason == closing.CLOSED_REASON
    with pytest.raises(EnrolmentError, match="closed"):
        enrol_many(session, study, 1)
    with pytest.raises(ParticipantClosedError, match="this study is closed"):
        complete_step(session, second, "welcome", {})
    with pytest.raises(ParticipantClosedError, match="this study is closed"):
        start_trial(session, first, "b1-practice-1")
    assert count(session, Participant, study_id=study.id) == 2
    (entry,) = entries(session, "study.close")
    assert entry.before == {"closed_at": None}
    assert entry.after["abandoned_trials"] == [running.id]


def test_a_study_closes_once(session, study):
    close_study(session, study, actor=ACTOR)
    closed_at = study.closed_at
    with pytest.raises(ActionError, match="closed since"):
        close_study(session, study, actor=ACTOR)
    session.refresh(study)
    assert study.closed_at == closed_at
    assert len(entries(session, "study.close")) == 1


def test_closing_whose_audit_fails_leaves_the_study_open(session, study, monkeypatch):
    monkeypatch.setattr(closing, "record", failing_record)
    with pytest.raises(RuntimeError):
        close_study(session, study, actor=ACTOR)
    session.refresh(study)
    assert study.closed_at is None


# ---- adding, withdrawing, excluding: audited given an actor ----


def test_creating_and_adding_participants_are_audited_one_entry_each(session):
    created, enrolled = create_study(
        session, SHORT, 2, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=1, actor=ACTOR
    )
    added = enrol_many(session, created, 3, actor=ACTOR)
    (made,) = entries(session, "study.create")
    assert made.study_id == created.id
    assert made.after["participants"] == 2
    codes = [entry.participant_code for entry in entries(session, "participant.add")]
    assert codes == [p.code for p in [*enrolled, *added]] == ["P01", "P02", "P03", "P04", "P05"]


def test_withdraw_and_exclude_record_the_status_before_and_after(session, study):
    first, second = participants_of(session, study)
    complete_step(session, first, "welcome", {})
    withdraw(session, first, actor=ACTOR)
    exclude(session, second, actor=ACTOR)
    (withdrawn,) = entries(session, "participant.withdraw")
    (excluded,) = entries(session, "participant.exclude")
    assert (withdrawn.participant_code, withdrawn.before, withdrawn.after["status"]) == (
        "P01",
        {"status": "active"},
        "withdrawn",
    )
    assert (excluded.participant_code, excluded.before, excluded.after["status"]) == (
        "P02",
        {"status": "enrolled"},
        "excluded",
    )
    with pytest.raises(EnrolmentError, match="already withdrawn"):
        withdraw(session, first, actor=ACTOR)
    assert len(entries(session, "participant.withdraw")) == 1


# ---- input settings ----


def test_input_settings_apply_from_the_next_trial_and_are_audited(session, study):
    first, _ = participants_of(session, study)
    mapping = {"deadZone": 0.3, "axes": {"x": [0, 1], "y": [1, -1], "twist": None}}
    walk_to(session, first, "b1-practice-1")  # past the joystick step, where the participant sets theirs
    set_input_settings(session, first, dead_zone=0.2, speed_scale=0.5, mapping=mapping, actor=ACTOR)
    session.refresh(first)
    assert (first.dead_zone, first.speed_scale) == (0.2, 0.5)
    assert first.mapping["deadZone"] == 0.2  # the mapping and the setting agree
    trial = start_trial(session, first, "b1-practice-1")
    assert trial.settings["dead_zone"] == 0.2
    assert trial.settings["linear_speed_m_s"] == pytest.approx(study.settings["linear_speed_m_s"] * 0.5)
    assert trial.settings["angular_speed_rad_s"] == pytest.approx(study.settings["angular_speed_rad_s"] * 0.5)
    (entry,) = entries(session, "participant.input_settings")
    assert entry.before["speed_scale"] == 1.0
    assert entry.after["speed_scale"] == 0.5
    assert entry.after["dead_zone"] == 0.2


@pytest.mark.parametrize(
    ("dead_zone", "speed_scale", "mapping"),
    [
        (1.0, 1.0, None),  # the dead zone is a fraction below full deflection
        (MAX_DEAD_ZONE + 0.01, 1.0, None),
        (-0.1, 1.0, None),
        (math.nan, 1.0, None),
        (True, 1.0, None),
        (0.1, 0.0, None),  # the speed scale is above 0
        (0.1, -1.0, None),
        (0.1, math.inf, None),
        (
            0.1,
            MAX_ANGULAR_SPEED_RAD_S / 0.6 + 0.1,
            None,
        ),  # the study's 0.6 rad/s cap may not pass the wrist's
        (0.1, 1.0, ["not", "an", "object"]),
    ],
)
def test_bad_input_settings_are_refused_and_change_nothing(session, study, dead_zone, speed_scale, mapping):
    first, _ = participants_of(session, study)
    before = (first.dead_zone, first.speed_scale, first.mapping)
    with pytest.raises(ActionError):
        set_input_settings(
            session, first, dead_zone=dead_zone, speed_scale=speed_scale, mapping=mapping, actor=ACTOR
        )
    session.refresh(first)
    assert (first.dead_zone, first.speed_scale, first.mapping) == before
    assert entries(session, "participant.input_settings") == []


def test_input_settings_of_a_participant_who_left_stay(session, study):
    first, _ = participants_of(session, study)
    withdraw(session, first)
    with pytest.raises(ActionError, match="withdrawn"):
        set_input_settings(session, first, dead_zone=0.2, speed_scale=1.0, mapping=None, actor=ACTOR)


def test_input_settings_whose_audit_fails_are_not_stored(session, study, monkeypatch):
    monkeypatch.setattr(input_settings, "record", failing_record)
    first, _ = participants_of(session, study)
    with pytest.raises(RuntimeError):
        set_input_settings(session, first, dead_zone=0.5, speed_scale=1.0, mapping=None, actor=ACTOR)
    session.refresh(first)
    assert first.dead_zone != 0.5


def test_an_experimenters_action_is_not_the_participant_being_seen(session, study):
    first, _ = participants_of(session, study)
    assert first.last_seen_at is None
    set_input_settings(session, first, dead_zone=0.2, speed_scale=1.0, mapping=None, actor=ACTOR)
    add_note(session, first, "Called to reschedule.", actor=ACTOR)
    session.refresh(first)
    assert first.last_seen_at is None


# ---- notes ----


def test_notes_are_kept_in_order_and_their_audit_holds_no_text(session, study):
    first, _ = participants_of(session, study)
    add_note(session, first, "  Wore glasses.  ", actor=ACTOR)
    add_note(session, first, "Left hand on the stick.", actor=ACTOR)
    assert [note.text for note in notes_of(session, first)] == ["Wore glasses.", "Left hand on the stick."]
    assert [note.author for note in notes_of(session, first)] == [ACTOR, ACTOR]
    logged = entries(session, "participant.note")
    assert [entry.after["characters"] for entry in logged] == [
        len("Wore glasses."),
        len("Left hand on the stick."),
    ]
    assert all("glasses" not in str(entry.after) for entry in logged)


@pytest.mark.parametrize("text", ["", "   ", "x" * 2001])
def test_an_empty_or_too_long_note_is_refused(session, study, text):
    first, _ = participants_of(session, study)
    with pytest.raises(ActionError, match="1 to 2000"):
        add_note(session, first, text, actor=ACTOR)
    assert count(session, ParticipantNote) == 0
    assert entries(session, "participant.note") == []


def test_a_note_whose_audit_fails_is_not_stored(session, study, monkeypatch):
    monkeypatch.setattr(notes, "record", failing_record)
    first, _ = participants_of(session, study)
    with pytest.raises(RuntimeError):
        add_note(session, first, "Lost.", actor=ACTOR)
    assert count(session, ParticipantNote) == 0


# ---- deleting data ----


def stored_ticks(session, trial) -> None:
    """A tick batch and an event of ``trial``, as the recorder stores them."""
    session.add(
        TickBatch(
            trial_id=trial.id,
            preset_version=trial.preset_version,
            seq=0,
            first_tick=0,
            n_ticks=10,
            t_first=0.0,
            t_last=0.15,
            data=b"\x00" * 16,
        )
    )
    session.add(
        TrialEvent(trial_id=trial.id, preset_version=trial.preset_version, tick=0, t=0.0, kind="start")
    )
    session.commit()


def test_deleting_data_removes_everything_of_theirs_and_keeps_the_row_withdrawn(session, study):
    first, second = participants_of(session, study)
    walk_to(session, first, "b1-practice-1")
    trial = start_trial(session, first, "b1-practice-1")
    stored_ticks(session, trial)
    finish_trial(session, trial.id, "success", METRICS, ticks=10)
    walk_to(session, first, "b2-tutorial")  # the first block's TLX and Likert answered
    add_note(session, first, "Asked for their data to be deleted.", actor=ACTOR)
    walk_to(session, second, "b1-tutorial")  # someone else's data stay
    others = count(session, Response, participant_id=second.id)
    assert count(session, Response, participant_id=first.id) == 3  # demographics, TLX, Likert
    counts = delete_data(session, first, actor=ACTOR, reason="their e-mail of today")
    session.refresh(first)
    assert first.status == "withdrawn"
    assert first.data_deleted_at is not None
    assert (first.age, first.handedness) == (None, None)
    for table in (Trial, Response, Ranking, ParticipantNote):
        assert count(session, table, participant_id=first.id) == 0
    assert count(session, TickBatch) == 0
    assert count(session, TrialEvent) == 0
    assert count(session, Response, participant_id=second.id) == others
    assert counts["trials"] == 3
    assert counts["tick_batches"] == 1
    assert counts["notes"] == 1
    (entry,) = entries(session, "participant.delete_data")
    assert entry.after["deleted"] == counts
    assert entry.reason == "their e-mail of today"
    stored = {**entry.after, "data_deleted_at": None}  # its time may hold the digits 30
    assert "30" not in str(stored)  # not the age they gave
    assert "left" not in str(stored)  # nor their handedness
    # The slot bookkeeping: the row still holds its slot and code; the slot is free
    # (they left), the next participant takes it, and the code is not handed out again.
    assert free_slots(session, study) == [first.slot]
    (third,) = enrol_many(session, study, 1)
    assert (third.slot, third.code) == (first.slot, "P03")


def test_deleting_data_is_refused_while_a_trial_runs_and_done_once(session, study):
    first, _ = participants_of(session, study)
    walk_to(session, first, "b1-practice-1")
    trial = start_trial(session, first, "b1-practice-1")
    with pytest.raises(ActionError, match="running: stop it first"):
        delete_data(session, first, actor=ACTOR)
    assert count(session, Trial, participant_id=first.id) >= 1
    finish_trial(session, trial.id, "abandoned")
    delete_data(session, first, actor=ACTOR)
    with pytest.raises(ActionError, match="were deleted"):
        delete_data(session, first, actor=ACTOR)
    with pytest.raises(ActionError, match="were deleted"):
        add_note(session, first, "After.", actor=ACTOR)
    assert len(entries(session, "participant.delete_data")) == 1


def test_a_participant_whose_data_were_deleted_changes_nothing_through_their_link(session, study):
    first, _ = participants_of(session, study)
    delete_data(session, first, actor=ACTOR)
    with pytest.raises(ParticipantClosedError):
        complete_step(session, first, "welcome", {})


# ---- invalidating a trial and running its step again ----


def test_only_a_finished_practice_or_recorded_trial_can_be_marked_invalid(session, study):
    first, _ = participants_of(session, study)
    walk_to(session, first, "b1-tutorial")
    free = start_trial(session, first, "b1-tutorial")
    do_step(session, first)  # the tutorial's free practice ends as abandoned
    running = start_trial(session, first, "b1-practice-1")
    for trial in (free, running):
        with pytest.raises(ActionError, match="only a finished"):
            invalidate_trial(session, trial.id, "a fault", actor=ACTOR)
    finish_trial(session, running.id, "interrupted")
    with pytest.raises(ActionError, match="only a finished"):
        invalidate_trial(session, running.id, "a fault", actor=ACTOR)
    with pytest.raises(ActionError, match="no trial has id"):
        invalidate_trial(session, 10_000, "a fault", actor=ACTOR)
    assert entries(session, "trial.invalidate") == []


@pytest.mark.parametrize("reason", ["", "  ", "x" * 1001])
def test_a_trial_is_marked_invalid_only_with_a_reason(session, study, reason):
    first, _ = participants_of(session, study)
    walk_to(session, first, "b1-trial-1")
    (done,) = session.exec(select(Trial).where(Trial.step_key == "b1-practice-1")).all()
    with pytest.raises(ActionError, match="reason"):
        invalidate_trial(session, done.id, reason, actor=ACTOR)
    session.refresh(done)
    session.refresh(first)
    assert done.outcome == "success"
    assert first.redo_steps == []


def test_an_invalidated_trials_step_is_the_next_step_and_runs_as_a_new_attempt(session, study):
    first, _ = participants_of(session, study)
    walk_to(session, first, "b1-tlx")
    (done,) = session.exec(select(Trial).where(Trial.step_key == "b1-trial-1")).all()
    invalidate_trial(session, done.id, "the participant was called away", actor=ACTOR)
    session.refresh(done)
    assert (done.outcome, done.outcome_reason) == ("invalidated", "the participant was called away")
    assert done.completion_time_s == METRICS.completion_time_s  # the log and metrics stay
    assert current_step(session, first).key == "b1-trial-1"
    shown = view(session, first)
    assert shown["step"]["key"] == "b1-trial-1"
    assert shown["number"] == [s.key for s in participant_plan(session, first)].index("b1-trial-1") + 1
    with pytest.raises(StepError, match="current step is 'b1-trial-1'"):
        complete_step(session, first, "b1-tlx", {})  # the plan waits
    again = start_trial(session, first, "b1-trial-1")
    assert again.attempt == done.attempt + 1
    assert again.seed != done.seed
    finish_trial(session, again.id, "timeout", METRICS)
    session.refresh(first)
    assert first.redo_steps == []
    assert current_step(session, first).key == "b1-tlx"  # the plan goes on where it was
    (entry,) = entries(session, "trial.invalidate")
    assert entry.trial_id == done.id
    assert entry.before["outcome"] == "success"
    assert entry.after["queued"] == "b1-trial-1"
    assert entry.reason == "the participant was called away"


def test_a_trial_of_the_plan_running_when_a_step_is_queued_ends_first(session, study):
    first, _ = participants_of(session, study)
    walk_to(session, first, "b1-trial-1")
    (practice,) = session.exec(select(Trial).where(Trial.step_key == "b1-practice-1")).all()
    running = start_trial(session, first, "b1-trial-1")
    invalidate_trial(session, practice.id, "a fault of the arm", actor=ACTOR)
    assert current_step(session, first).key == "b1-trial-1"  # the running trial's step stays current
    finish_trial(session, running.id, "success", METRICS)
    assert current_step(session, first).key == "b1-practice-1"  # then the queued step
    redo = start_trial(session, first, "b1-practice-1")
    finish_trial(session, redo.id, "success", METRICS)
    assert current_step(session, first).key == "b1-tlx"


def test_while_a_queued_steps_trial_runs_it_stays_the_current_step(session, study):
    """The plan is at the TLX, the queued trial step runs: the page (and a reload's start)
    must see that trial's step, not the plan's questionnaire after it."""
    first, _ = participants_of(session, study)
    walk_to(session, first, "b1-tlx")
    (done,) = session.exec(select(Trial).where(Trial.step_key == "b1-trial-1")).all()
    invalidate_trial(session, done.id, "the arm stalled", actor=ACTOR)
    redo = start_trial(session, first, "b1-trial-1")
    assert current_step(session, first).key == "b1-trial-1"
    assert view(session, first)["step"]["key"] == "b1-trial-1"
    assert start_trial(session, first, "b1-trial-1").id == redo.id, "a reload joins the running trial"
    with pytest.raises(StepError, match="current step is 'b1-trial-1'"):
        complete_step(session, first, "b1-tlx", {})
    finish_trial(session, redo.id, "success", METRICS)
    assert current_step(session, first).key == "b1-tlx"


def test_two_invalidated_trials_run_again_in_the_order_they_were_marked(session, study):
    """Marked the recorded trial first, then the practice trial before it in the plan:
    they run again in the order they were marked, then the plan goes on."""
    first, _ = participants_of(session, study)
    walk_to(session, first, "b1-tlx")
    by_key = {trial.step_key: trial for trial in session.exec(select(Trial).where(Trial.kind != "free"))}
    invalidate_trial(session, by_key["b1-trial-1"].id, "the participant looked away", actor=ACTOR)
    invalidate_trial(session, by_key["b1-practice-1"].id, "a fault of the arm", actor=ACTOR)
    ran = []
    for _ in range(2):
        ran.append(current_step(session, first).key)
        do_step(session, first)
    assert ran == ["b1-trial-1", "b1-practice-1"]
    assert current_step(session, first).key == "b1-tlx"
    attempts = session.exec(select(Trial.step_key, Trial.attempt).where(Trial.outcome == "success")).all()
    assert sorted(attempts) == [("b1-practice-1", 2), ("b1-trial-1", 2)]


def test_a_finished_participant_is_active_again_with_the_queued_step_then_finished(session, study):
    first, _ = participants_of(session, study)
    walk_to(session, first, "finish")
    session.refresh(first)
    assert first.status == "finished"
    (done,) = session.exec(select(Trial).where(Trial.step_key == "b2-trial-1")).all()
    invalidate_trial(session, done.id, "wrong system in the room", actor=ACTOR)
    session.refresh(first)
    assert (first.status, first.finished_at) == ("active", None)
    assert current_step(session, first).key == "b2-trial-1"
    do_step(session, first)
    session.refresh(first)
    assert first.status == "finished"
    assert first.finished_at is not None
    assert current_step(session, first).key == "finish"


def test_a_trial_of_a_participant_who_left_is_marked_invalid_and_nothing_is_queued(session, study):
    first, _ = participants_of(session, study)
    walk_to(session, first, "b1-trial-1")
    (practice,) = session.exec(select(Trial).where(Trial.step_key == "b1-practice-1")).all()
    withdraw(session, first)
    invalidate_trial(session, practice.id, "a fault", actor=ACTOR)
    session.refresh(first)
    session.refresh(practice)
    assert practice.outcome == "invalidated"
    assert first.redo_steps == []
    assert entries(session, "trial.invalidate")[0].after["queued"] is None


def test_an_invalidation_whose_audit_fails_changes_nothing(session, study, monkeypatch):
    from study.participants import invalidation

    first, _ = participants_of(session, study)
    walk_to(session, first, "b1-trial-1")
    (practice,) = session.exec(select(Trial).where(Trial.step_key == "b1-practice-1")).all()
    monkeypatch.setattr(invalidation, "record", failing_record)
    with pytest.raises(RuntimeError):
        invalidate_trial(session, practice.id, "a fault", actor=ACTOR)
    session.refresh(first)
    session.refresh(practice)
    assert practice.outcome == "success"
    assert first.redo_steps == []


def test_the_audit_log_is_newest_first_and_filtered_by_study(session, study):
    other, _ = create_study(
        session, SHORT, 1, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=5, actor=ACTOR
    )
    close_study(session, study, actor=ACTOR)
    newest = audit.entries(session)
    assert [entry.id for entry in newest] == sorted((entry.id for entry in newest), reverse=True)
    assert {entry.study_id for entry in audit.entries(session, study_id=other.id)} == {other.id}
