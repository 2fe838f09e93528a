"""How long a study takes (study/protocol/duration.py), against the built-in presets'
own numbers, worked out by hand from their files (study/protocol/presets/*.toml) and
the allowances (docs/study.md, "How long the study takes")."""

import pytest

from study.protocol.duration import estimate_duration, preset_duration, rounded_minutes
from study.protocol.flow import Step
from study.protocol.presets import load_preset

BEFORE_THE_BLOCKS_S = 60 + 180 + 60 + 180
"""welcome, consent, about you, the joystick check."""


def test_the_user_study_takes_about_two_hours_and_a_half_and_at_most_five_and_a_half():
    # 3 systems x 3 tasks = 9 blocks; a tutorial the first time each system comes: 3;
    # per block 1 practice + 2 recorded = 3 trials: 27 runs of at most 600 s; per block
    # a NASA-TLX (120 s) and the Likert items (60 s); no ranking; the finish page 0 s.
    pages_s = BEFORE_THE_BLOCKS_S + 3 * 300 + 27 * 30 + 9 * (120 + 60)
    assert pages_s == 3810
    estimate = preset_duration(load_preset("paper-user-study"))
    assert estimate.typical_s == pytest.approx(pages_s + 27 * 200)  # a run at a third of 600 s
    assert estimate.longest_s == pytest.approx(pages_s + 27 * 600)
    assert rounded_minutes(estimate.typical_s) == 155  # 153.5 minutes, rounded up to 5
    assert rounded_minutes(estimate.longest_s) == 335  # 333.5 minutes


def test_the_rotation_study_takes_about_forty_minutes():
    # 3 systems, 1 task: 3 blocks, 3 tutorials; per block 1 practice + 5 recorded = 6
    # trials: 18 runs of at most 60 s; no questionnaire per block; a ranking at the end.
    pages_s = BEFORE_THE_BLOCKS_S + 3 * 300 + 18 * 30 + 60
    estimate = preset_duration(load_preset("paper-rotation-study"))
    assert estimate.typical_s == pytest.approx(pages_s + 18 * 20)
    assert estimate.longest_s == pytest.approx(pages_s + 18 * 60)
    assert (rounded_minutes(estimate.typical_s), rounded_minutes(estimate.longest_s)) == (40, 55)


def test_only_trial_steps_add_their_run_and_a_free_practice_has_its_allowance_only():
    steps = [Step("welcome", "welcome"), Step("b1-tutorial", "tutorial", trial_kind="free")]
    assert estimate_duration(steps, 600.0).typical_s == 60 + 300
    steps.append(Step("b1-trial-1", "trial", trial_kind="recorded"))
    estimate = estimate_duration(steps, 90.0)
    assert (estimate.typical_s, estimate.longest_s) == (60 + 300 + 30 + 30, 60 + 300 + 30 + 90)


@pytest.mark.parametrize(("seconds", "minutes"), [(0, 0), (1, 5), (300, 5), (301, 10), (3600, 60)])
def test_minutes_are_rounded_up_to_five(seconds, minutes):
    assert rounded_minutes(seconds) == minutes
