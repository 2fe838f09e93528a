"""The built-in presets against the paper's protocols, and the loader's refusals."""

import math
from pathlib import Path

import pytest

import controllers
from scenes.registry import SCENE_NAMES, make_task
from scenes.tasks.rotation import TARGETS
from scenes.tasks.translation import POSITIONS
from study.errors import PresetError, StudyError, UnknownPresetError
from study.protocol.presets import (
    CONTROL_MODES,
    MODE_NAMES,
    ONE_MODE_SYSTEMS,
    PRESET_DIR,
    PRESET_NAMES,
    Preset,
    load_preset,
    load_preset_file,
)

USER, ROTATION, TRANSLATION = "paper-user-study", "paper-rotation-study", "paper-translation-study"
TRANSLATION_VERSION = f'version = "{load_preset(TRANSLATION).version}"'
"""The translation preset's version line, whatever its version (bumped at each change)."""


def test_the_three_experiments_of_the_paper_are_built_in():
    assert set(PRESET_NAMES) == {USER, ROTATION, TRANSLATION}


@pytest.mark.parametrize("name", [USER, ROTATION, TRANSLATION])
def test_every_preset_names_real_scenes_modes_and_systems(name):
    preset = load_preset(name)
    assert preset.name == name
    assert preset.version
    assert set(preset.task_names) <= set(SCENE_NAMES)
    assert set(preset.system_names) <= set(controllers.SYSTEM_NAMES)
    assert preset.usable(controllers.SYSTEM_NAMES) is preset
    for system in preset.systems:
        assert set(system.modes) <= set(controllers.system_modes(system.name))


def test_the_modes_agree_with_the_control_systems():
    assert set(CONTROL_MODES) == set(controllers.MODES)
    one_mode = {
        name: modes[0]
        for name in controllers.SYSTEM_NAMES
        if len(modes := controllers.system_modes(name)) == 1
    }
    assert one_mode == ONE_MODE_SYSTEMS
    assert set(MODE_NAMES) == {
        mode for name in controllers.SYSTEM_NAMES for mode in controllers.system_modes(name)
    }


@pytest.mark.parametrize("name", [USER, ROTATION, TRANSLATION])
def test_every_trials_scene_options_are_options_of_its_scene(name):
    for task in load_preset(name).tasks:
        for options in task.trial_options:
            assert make_task(task.scene, **options).options() == options


@pytest.mark.parametrize("name", [USER, ROTATION, TRANSLATION])
def test_every_preset_uses_the_papers_alpha_and_this_projects_speed_caps_and_pause_threshold(name):
    settings = load_preset(name).settings
    defaults = controllers.ControlSettings()
    assert settings.alpha_deg == 45.0
    assert settings.linear_speed_m_s == defaults.linear_speed_m_s
    assert settings.angular_speed_rad_s == defaults.angular_speed_rad_s
    assert settings.pause_threshold_s == 0.1
    assert settings.start_noise is True


SLOWEST_MEAN_S = {USER: 183.5, ROTATION: 10.06, TRANSLATION: 33.56}
"""The slowest mean completion time the paper reports for a condition of each experiment
[s]: Table II, SCL in Cabinet Opening; Table I, Cartesian rotation and Cartesian translation."""


@pytest.mark.parametrize("name", [USER, ROTATION, TRANSLATION])
def test_a_trial_as_slow_as_the_papers_slowest_mean_does_not_time_out(name):
    """The time limit is this project's choice (the paper states none), per preset."""
    assert load_preset(name).settings.trial_time_limit_s > SLOWEST_MEAN_S[name]


@pytest.mark.parametrize("name", [USER, ROTATION, TRANSLATION])
def test_a_limit_is_three_times_its_experiments_slowest_mean_in_whole_minutes(name):
    """Issue 17: at 5 minutes, one timeout among trials of about 5 s (rotation) or 12 s
    (translation) swamps a participant's mean, while the user study's slowest system
    (SCL in the cabinet, 183.5 s on average) would be cut off; the presets say why
    this rule."""
    limit_s = load_preset(name).settings.trial_time_limit_s
    assert limit_s == 60 * math.ceil(3 * SLOWEST_MEAN_S[name] / 60)


@pytest.mark.parametrize("name", [USER, ROTATION, TRANSLATION])
def test_the_paper_gave_a_tutorial_and_one_practice_trial_per_system(name):
    """ "Prior to each experiment, tutorials were provided for each control system": each
    preset is one experiment, so each system's tutorial comes once, before its first block."""
    preset = load_preset(name)
    assert preset.tutorial == "first-time"
    assert preset.practice_trials == 1


def test_the_user_study():
    preset = load_preset(USER)
    assert preset.system_names == ("png", "cartesian", "scl")
    assert preset.task_names == ("banana", "cereal", "cabinet")
    assert preset.task_order == "paper"
    assert preset.recorded_trials == 2
    assert preset.questionnaires_per_block == ["tlx", "likert"]
    assert preset.final is None
    assert preset.system("png").modes == preset.system("cartesian").modes == list(CONTROL_MODES)
    assert preset.system("scl").modes == ["scl"], "SCL has no mode switching"


def test_a_system_without_modes_gets_its_one_mode_when_none_are_given():
    data = load_preset(USER).protocol() | {"systems": [{"name": "png"}, {"name": "scl"}]}
    preset = Preset.from_protocol(data)
    assert preset.system("scl").modes == ["scl"]
    assert preset.system("png").modes == list(CONTROL_MODES)


@pytest.mark.parametrize("modes", [["translation"], ["translation", "rotation"], ["scl", "rotation"], []])
def test_a_system_without_modes_refuses_any_other(modes):
    data = load_preset(USER).protocol() | {"systems": [{"name": "png"}, {"name": "scl", "modes": modes}]}
    with pytest.raises(
        PresetError, match=r"systems\[2\]\.modes: scl has no mode switching: its one mode is 'scl'"
    ):
        Preset.from_protocol(data)


def test_a_mode_switching_system_refuses_scls_mode():
    data = load_preset(USER).protocol() | {"systems": [{"name": "png", "modes": ["scl"]}]}
    with pytest.raises(PresetError, match=r"systems\[1\]\.modes"):
        Preset.from_protocol(data)


def test_the_rotation_study():
    preset = load_preset(ROTATION)
    assert preset.system_names == ("png", "png-vel", "cartesian")
    assert all(system.modes == ["rotation"] for system in preset.systems)
    assert preset.task_names == ("rotation",)
    assert preset.recorded_trials == 5
    assert preset.questionnaires_per_block == []
    assert preset.final == "ranking"
    targets = [options["target"] for options in preset.tasks[0].trial_options]
    assert sorted(targets) == sorted(TARGETS)


def test_the_translation_study_covers_both_goalposts_twice_in_a_balanced_order():
    preset = load_preset(TRANSLATION)
    assert preset.system("png").modes == ["translation"]
    assert preset.system("cartesian").modes == list(CONTROL_MODES)
    assert preset.task_names == ("translation",)
    assert preset.questionnaires_per_block == []
    assert preset.final == "preference"
    positions = [options["position"] for options in preset.tasks[0].trial_options]
    assert sorted(positions) == sorted([*POSITIONS, *POSITIONS])
    mean_place = {p: sum(i for i, q in enumerate(positions) if q == p) / 2 for p in POSITIONS}
    assert len(set(mean_place.values())) == 1


def test_a_preset_survives_the_round_trip_through_a_studys_stored_protocol():
    preset = load_preset(TRANSLATION)
    assert Preset.from_protocol(preset.protocol()) == preset


def test_an_unknown_preset_lists_the_valid_ones():
    with pytest.raises(UnknownPresetError) as raised:
        load_preset("paper-user-studdy")
    assert isinstance(raised.value, StudyError)
    for name in PRESET_NAMES:
        assert name in str(raised.value)


def test_a_system_that_is_not_implemented_is_refused():
    data = load_preset(USER).protocol() | {"systems": [{"name": "png"}, {"name": "pgn"}]}
    with pytest.raises(PresetError, match=r"'pgn'.*valid systems: cartesian, png, png-vel, scl"):
        Preset.from_protocol(data).usable(controllers.SYSTEM_NAMES)


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def edited(tmp_path: Path, old: str, new: str, preset: str = TRANSLATION) -> Path:
    text = (PRESET_DIR / f"{preset}.toml").read_text()
    assert old in text
    return write(tmp_path, preset, text.replace(old, new, 1))


def test_a_lab_can_edit_a_copy_of_a_preset(tmp_path):
    path = edited(tmp_path, "recorded_trials = 4", "recorded_trials = 5")
    path = write(
        tmp_path,
        TRANSLATION,
        path.read_text().replace(
            '    { position = "left" },\n]', '    { position = "left" },\n    { position = "left" },\n]'
        ),
    )
    assert load_preset_file(path).recorded_trials == 5


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("alpha_deg = 45.0", "alpha_deg = 120.0", r"settings\.alpha_deg"),
        ("alpha_deg = 45.0", 'alpha_deg = "45"', r"settings\.alpha_deg"),
        ("start_noise = true", 'start_noise = "yes"', r"settings\.start_noise"),
        ("trial_time_limit_s = 120.0", "trial_time_limit_s = 0", r"settings\.trial_time_limit_s"),
        ('tutorial = "first-time"', 'tutorial = "always"', r"tutorial"),
        ("recorded_trials = 4", "recorded_trials = 3", r"trial_options"),
        ('final = "preference"', 'final = "vote"', r"final"),
        ('modes = ["translation"]', 'modes = ["sweep"]', r"systems\[1\]\.modes"),
        ('modes = ["translation"]', "modes = []", r"systems\[1\]\.modes"),
        ('task_order = "paper"', 'task_order = "random"', r"task_order"),
        (TRANSLATION_VERSION, "", r"version"),
        (TRANSLATION_VERSION, f'{TRANSLATION_VERSION}\ncolour = "blue"', r"colour"),
        ('name = "cartesian"', 'name = "png"', r"systems"),
    ],
)
def test_a_bad_field_is_refused_naming_the_file_and_the_field(tmp_path, old, new, field):
    path = edited(tmp_path, old, new)
    with pytest.raises(PresetError, match=field) as raised:
        load_preset_file(path)
    assert str(raised.value).startswith(str(path))


def test_a_name_that_differs_from_the_file_is_refused(tmp_path):
    path = edited(tmp_path, TRANSLATION_VERSION, f'name = "other"\n{TRANSLATION_VERSION}')
    with pytest.raises(PresetError, match="name"):
        load_preset_file(path)


def test_a_file_that_is_not_toml_is_refused_naming_it(tmp_path):
    path = write(tmp_path, "broken", "version = \n")
    with pytest.raises(PresetError, match=r"broken\.toml.*TOML"):
        load_preset_file(path)


def test_a_missing_file_is_refused_naming_it(tmp_path):
    with pytest.raises(PresetError, match="missing"):
        load_preset_file(tmp_path / "missing.toml")


def test_a_ranking_needs_two_systems():
    data = load_preset(ROTATION).protocol()
    data["systems"] = data["systems"][:1]
    with pytest.raises(PresetError, match="final"):
        Preset.from_protocol(data)
