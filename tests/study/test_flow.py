"""A participant's plan against the protocol: blocks, tutorials, trials, questionnaires."""

import re
from collections import Counter

import pytest
from hypothesis import given
from hypothesis import strategies as st

import controllers
from scenes.registry import SCENE_NAMES
from study.errors import PlanError, StudyError
from study.protocol.flow import PRACTICE_SCENE, Step, plan, system_labels
from study.protocol.presets import PRESET_NAMES, Preset, load_preset

PRESETS = {name: load_preset(name) for name in PRESET_NAMES}
OPENING = ["welcome", "consent", "about_you", "joystick"]


def blocks_of(steps: list[Step]) -> dict[int, list[Step]]:
    blocks: dict[int, list[Step]] = {}
    for step in steps:
        if step.block is not None:
            blocks.setdefault(step.block, []).append(step)
    return blocks


def check_plan(preset: Preset, system_order: list[str], task_order: list[str]) -> list[Step]:
    """Every invariant of a plan; returns it for further checks."""
    steps = plan(preset, system_order, task_order)
    keys = [step.key for step in steps]
    assert len(set(keys)) == len(keys)
    assert [step.kind for step in steps[:4]] == OPENING
    assert steps[-1].kind == "finish"
    endings = [step.kind for step in steps if step.kind in ("ranking", "preference")]
    assert endings == ([preset.final] if preset.final else [])
    if preset.final:
        assert steps[-2].kind == preset.final

    blocks = blocks_of(steps)
    assert list(blocks) == list(range(1, len(preset.systems) * len(preset.tasks) + 1))
    positions = [i for i, step in enumerate(steps) if step.block is not None]
    assert positions == list(range(positions[0], positions[-1] + 1)), "a block's steps are contiguous"
    pairs = [(block[-1].task, block[-1].system) for block in blocks.values()]
    assert pairs == [(task, system) for task in task_order for system in system_order]

    first_block = {
        system: min(b for b, block in blocks.items() if block[0].system == system) for system in system_order
    }
    for number, block in blocks.items():
        system, task = block[-1].system, block[-1].task
        assert {step.system for step in block} == {system}
        assert {tuple(step.modes) for step in block} == {tuple(preset.system(system).modes)}
        kinds = [step.kind if step.kind == "tutorial" else step.trial_kind or step.kind for step in block]
        has_tutorial = {
            "first-time": number == first_block[system],  # the system's first block in the study
            "every-task": True,  # each task's first block of the system: its one block in the task
            "none": False,
        }[preset.tutorial]
        tutorial = ["tutorial"] if has_tutorial else []
        expected = (
            tutorial
            + ["practice"] * preset.practice_trials
            + ["recorded"] * preset.recorded_trials
            + list(preset.questionnaires_per_block)
        )
        assert kinds == expected
        for step in block:
            assert step.task == (PRACTICE_SCENE if step.kind == "tutorial" else task)
        for trial_kind in ("practice", "recorded"):
            indexes = [step.index for step in block if step.trial_kind == trial_kind]
            assert indexes == list(range(1, len(indexes) + 1))
    return steps


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_the_plan_of_every_preset_in_its_listed_orders(name):
    preset = PRESETS[name]
    check_plan(preset, list(preset.system_names), list(preset.task_names))


@given(data=st.data())
def test_the_plan_of_any_orders_keeps_every_invariant(data):
    preset = PRESETS[data.draw(st.sampled_from(PRESET_NAMES))]
    system_order = data.draw(st.permutations(preset.system_names))
    task_order = data.draw(st.permutations(preset.task_names))
    check_plan(preset, system_order, task_order)


def test_the_user_study_per_task_and_system():
    preset = PRESETS["paper-user-study"].usable(controllers.SYSTEM_NAMES)
    steps = check_plan(preset, ["cartesian", "png", "scl"], ["cabinet", "banana", "cereal"])
    assert len(blocks_of(steps)) == 9
    first = [step.key for step in steps if step.block == 1]
    assert first == ["b1-tutorial", "b1-practice-1", "b1-trial-1", "b1-trial-2", "b1-tlx", "b1-likert"]
    assert next(step.key for step in steps if step.block == 4) == "b4-practice-1"
    tutorials = [(step.block, step.system) for step in steps if step.kind == "tutorial"]
    assert tutorials == [(1, "cartesian"), (2, "png"), (3, "scl")]
    assert {step.modes for step in steps if step.system == "scl"} == {("scl",)}
    assert [step.kind for step in steps if step.block is None] == [*OPENING, "finish"]


def test_the_rotation_study_names_a_target_for_each_recorded_trial():
    preset = PRESETS["paper-rotation-study"]
    steps = check_plan(preset, ["png-vel", "cartesian", "png"], ["rotation"])
    for system in preset.system_names:
        trials = [s for s in steps if s.system == system and s.trial_kind == "recorded"]
        assert len(trials) == 5
        assert len({step.scene_options["target"] for step in trials}) == 5
        assert {step.modes for step in trials} == {("rotation",)}
    assert steps[-2] == Step("ranking", "ranking")


def test_the_translation_study_passes_both_goalposts_twice_with_each_system():
    preset = PRESETS["paper-translation-study"]
    steps = check_plan(preset, ["cartesian", "png"], ["translation"])
    for system in preset.system_names:
        trials = [s for s in steps if s.system == system and s.trial_kind == "recorded"]
        assert Counter(step.scene_options["position"] for step in trials) == {"left": 2, "right": 2}
    assert steps[-2] == Step("preference", "preference")


def test_trial_steps_run_in_real_scenes():
    assert PRACTICE_SCENE in SCENE_NAMES
    for preset in PRESETS.values():
        for step in plan(preset, list(preset.system_names), list(preset.task_names)):
            if step.kind in ("trial", "tutorial"):
                assert step.task in SCENE_NAMES


def test_keys_are_stable_and_say_where_they_are():
    preset = PRESETS["paper-user-study"]
    orders = (list(preset.system_names), list(preset.task_names))
    assert plan(preset, *orders) == plan(preset, *orders)
    pattern = re.compile(
        r"^(welcome|consent|about-you|joystick|finish|ranking|preference|b\d+-(tutorial|tlx|likert|practice-\d+|trial-\d+))$"
    )
    for step in plan(preset, *orders):
        assert pattern.match(step.key), step.key
        if step.block is not None:
            assert step.key.startswith(f"b{step.block}-")


def test_no_tutorial_when_the_preset_has_none():
    data = PRESETS["paper-user-study"].protocol() | {"tutorial": "none", "practice_trials": 0}
    preset = Preset.from_protocol(data)
    steps = check_plan(preset, list(preset.system_names), list(preset.task_names))
    assert not [step for step in steps if step.kind == "tutorial" or step.trial_kind == "practice"]


def with_tutorial(when) -> Preset:
    return Preset.from_protocol(PRESETS["paper-user-study"].protocol() | {"tutorial": when})


def test_a_tutorial_before_each_tasks_block_of_each_system_when_the_preset_asks():
    """The paper: "Prior to each experiment, tutorials were provided for each control
    system"; "every-task" gives them before every task's block of each system."""
    preset = with_tutorial("every-task")
    steps = check_plan(preset, ["scl", "png", "cartesian"], ["cereal", "banana", "cabinet"])
    tutorials = [(step.block, step.system) for step in steps if step.kind == "tutorial"]
    assert tutorials == [(n + 1, system) for n, system in enumerate(["scl", "png", "cartesian"] * 3)]
    for block in blocks_of(steps).values():
        assert [step.kind for step in block][:2] == ["tutorial", "trial"], "the tutorial opens the block"


@pytest.mark.parametrize(("stored", "read"), [(True, "first-time"), (False, "none")])
def test_a_study_stored_before_the_three_tutorial_settings_still_loads_as_it_meant(stored, read):
    """Studies made before issue 17 stored ``tutorial`` as true (the first time each system
    comes) or false; their stored protocols must still load, with the same plan."""
    old = with_tutorial(stored)
    assert old.tutorial == read
    orders = (["png", "scl", "cartesian"], ["banana", "cereal", "cabinet"])
    assert plan(old, *orders) == plan(with_tutorial(read), *orders)


@pytest.mark.parametrize("when", ["every-time", "each-task", 1, None])
def test_a_tutorial_setting_that_is_not_one_of_the_three_is_refused_naming_them(when):
    with pytest.raises(StudyError, match=r"tutorial.*'first-time', 'every-task' or 'none'"):
        with_tutorial(when)


def test_a_steps_scene_options_are_its_own():
    preset = PRESETS["paper-translation-study"]
    step = next(s for s in plan(preset, ["png", "cartesian"], ["translation"]) if s.trial_kind == "recorded")
    step.scene_options["position"] = "elsewhere"
    assert preset.tasks[0].trial_options[0]["position"] == "left"


@pytest.mark.parametrize(
    ("systems", "tasks"),
    [
        (["png"], ["translation"]),
        (["png", "png"], ["translation"]),
        (["png", "scl"], ["translation"]),
        (["png", "cartesian"], ["banana"]),
        (["png", "cartesian"], []),
        ("png", ["translation"]),
    ],
)
def test_orders_that_do_not_fit_the_preset_are_refused(systems, tasks):
    with pytest.raises(PlanError, match="is not an order of the preset's") as raised:
        plan(PRESETS["paper-translation-study"], systems, tasks)
    assert isinstance(raised.value, StudyError)


@given(st.permutations(["png", "cartesian", "scl", "png-vel"]))
def test_labels_follow_the_order_in_which_the_participant_meets_the_systems(order):
    labels = system_labels(order)
    preset = Preset.from_protocol(
        PRESETS["paper-user-study"].protocol() | {"systems": [{"name": name} for name in order]}
    )
    met = list(dict.fromkeys(s.system for s in plan(preset, order, list(preset.task_names)) if s.system))
    assert [labels[name] for name in met] == ["System A", "System B", "System C", "System D"]


def test_labels_need_distinct_systems():
    with pytest.raises(PlanError):
        system_labels(["png", "png"])
    assert system_labels([]) == {}
    assert list(system_labels([f"s{i}" for i in range(26)]).values())[-1] == "System Z"
    with pytest.raises(PlanError, match="26"):
        system_labels([f"s{i}" for i in range(27)])
