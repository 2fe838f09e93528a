"""The study settings' bounds and how a refusal is said (findings of the experimenter's
walk, items 4 and 3): no pinch faster than the Kinova Gen3 moves its tool (datasheet:
maximum Cartesian translation speed 50 cm/s), no trial longer than an hour, and no
pause threshold a trial cannot hold. Each refusal names the setting, what it may hold
and what it got, and changes nothing. SQLite and PostgreSQL."""

from __future__ import annotations

import pytest
from sqlmodel import select

from study.errors import PresetError
from study.participants.actions import ActionError
from study.participants.input_settings import set_input_settings
from study.participants.invalidation import invalidate_trial
from study.participants.study_settings import SettingsError, edit_settings
from study.protocol.presets import PRESET_DIR, PRESET_NAMES, StudySettings, load_preset, load_preset_file
from study.storage.tables import Trial
from tests.study.test_management import ACTOR, entries, participants_of
from tests.study.test_progress import walk_to

DATASHEET_TOP_SPEED_M_S = 0.5
"""Kinova Gen3 datasheet: maximum Cartesian translation speed, 50 cm/s."""
AN_HOUR_S = 3600.0


@pytest.mark.parametrize(
    ("changes", "key", "words"),
    [
        ({"linear_speed_m_s": 100.0}, "linear_speed_m_s", "at most 0.5, got 100"),
        ({"linear_speed_m_s": DATASHEET_TOP_SPEED_M_S + 0.01}, "linear_speed_m_s", "at most 0.5"),
        ({"trial_time_limit_s": 1e9}, "trial_time_limit_s", "at most 3600"),
        ({"trial_time_limit_s": AN_HOUR_S + 1}, "trial_time_limit_s", "at most 3600"),
        ({"trial_time_limit_s": 8.0, "pause_threshold_s": 1e3}, "pause_threshold_s", "below the trial time"),
        ({"trial_time_limit_s": 8.0, "pause_threshold_s": 8.0}, "pause_threshold_s", "(8 s), got 8"),
        ({"pause_threshold_s": -1.0}, "pause_threshold_s", "above 0"),
        ({"alpha_deg": 0.0}, "alpha_deg", "above 0 and at most 90, got 0"),
        ({"angular_speed_rad_s": 2.0}, "angular_speed_rad_s", "at most 1.22, got 2"),
    ],
)
def test_settings_out_of_bounds_are_refused_saying_the_range_and_change_nothing(
    session, study, changes, key, words
):
    before = dict(study.settings)
    with pytest.raises(SettingsError) as refused:
        edit_settings(session, study, changes, actor=ACTOR)
    assert list(refused.value.problems) == [key]
    assert words in refused.value.problems[key]
    assert "Input should" not in str(refused.value)  # the house style, not pydantic's words
    assert str(refused.value).startswith(f"{key}: a number ")
    session.refresh(study)
    assert study.settings == before
    assert entries(session, "study.settings") == []


def test_the_bounds_themselves_are_allowed(session, study):
    edit_settings(
        session,
        study,
        {
            "linear_speed_m_s": DATASHEET_TOP_SPEED_M_S,
            "trial_time_limit_s": AN_HOUR_S,
            "pause_threshold_s": AN_HOUR_S - 1,
        },
        actor=ACTOR,
    )
    session.refresh(study)
    assert study.settings["linear_speed_m_s"] == DATASHEET_TOP_SPEED_M_S
    assert study.settings["trial_time_limit_s"] == AN_HOUR_S


def test_every_problem_is_said_at_once(session, study):
    with pytest.raises(SettingsError) as refused:
        edit_settings(
            session, study, {"alpha_deg": 100.0, "start_noise": "yes", "task_order": "backwards"}, actor=ACTOR
        )
    assert set(refused.value.problems) == {"alpha_deg", "start_noise", "task_order"}
    assert refused.value.problems["start_noise"] == "true or false, got 'yes'"


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_every_built_in_preset_still_loads_within_the_bounds(name):
    settings = load_preset(name).settings
    assert 0 < settings.linear_speed_m_s <= DATASHEET_TOP_SPEED_M_S
    assert 0 < settings.pause_threshold_s < settings.trial_time_limit_s <= AN_HOUR_S


def test_a_preset_file_whose_pause_outlasts_its_trials_is_refused_naming_the_field(tmp_path):
    text = (PRESET_DIR / "paper-translation-study.toml").read_text()
    path = tmp_path / "long-pause.toml"
    path.write_text(text.replace("pause_threshold_s = 0.1", "pause_threshold_s = 400.0"))
    with pytest.raises(PresetError, match="pause_threshold_s must be shorter than trial_time_limit_s"):
        load_preset_file(path)


def test_study_settings_refuse_a_pause_as_long_as_the_trial():
    with pytest.raises(ValueError, match="pause_threshold_s"):
        StudySettings(trial_time_limit_s=5.0, pause_threshold_s=5.0)


def test_a_speed_scale_may_not_take_the_pinch_past_the_arms_top_speed(session, study):
    edit_settings(session, study, {"linear_speed_m_s": 0.4}, actor=ACTOR)
    first, _ = participants_of(session, study)
    # 1.5 keeps the angular cap (0.6 rad/s) under the wrist's 1.22, but 0.4 m/s times 1.5 = 0.6 m/s > 0.5.
    with pytest.raises(ActionError, match=r"at most 1\.25"):
        set_input_settings(session, first, dead_zone=0.1, speed_scale=1.5, mapping=None, actor=ACTOR)
    session.refresh(first)
    assert first.speed_scale == 1.0
    set_input_settings(session, first, dead_zone=0.1, speed_scale=1.25, mapping=None, actor=ACTOR)


def test_a_trial_marked_invalid_twice_says_it_is_already(session, study):
    first, _ = participants_of(session, study)
    walk_to(session, first, "b1-trial-1")
    (done,) = session.exec(select(Trial).where(Trial.step_key == "b1-practice-1")).all()
    invalidate_trial(session, done.id, "the arm stalled", actor=ACTOR)
    with pytest.raises(ActionError, match=rf"trial {done.id} is marked invalid already \(the arm stalled\)"):
        invalidate_trial(session, done.id, "the arm stalled", actor=ACTOR)
    assert len(entries(session, "trial.invalidate")) == 1


def test_a_pause_past_the_time_limit_is_said_with_the_other_problems(session, study):
    changes = {"linear_speed_m_s": 100.0, "trial_time_limit_s": 8.0, "pause_threshold_s": 1000.0}
    with pytest.raises(SettingsError) as refused:
        edit_settings(session, study, changes, actor=ACTOR)
    assert set(refused.value.problems) == {"linear_speed_m_s", "pause_threshold_s"}
    assert "below the trial time limit (8 s), got 1000" in refused.value.problems["pause_threshold_s"]
