"""The simulated person's timings (server/bot/human.py), as the driver keeps them
(server/bot/driver.py) and as the study counts them (study/metrics.py): a mode
switch is the stick let go for the person's switch pause, the press, and as long again
before the stick moves in the new mode, so one switch is one pause by the study's
definition (the stick at neutral for at least its threshold, 0.1 s, between two
inputs); a new part of the task begins after the person's look at the scene; a mode
whose stick sets a position is left with its tilt held through the press; and what
the person acts on is what the view showed a reaction time ago."""

from collections import deque
from types import SimpleNamespace

import numpy as np
import pytest

from controllers.policies import TaskCommand
from server.bot.driver import MIN_MODE_S, Driver
from server.bot.hands import Hands, Tool, hands_for
from server.bot.human import Hand, Person
from server.bot.trial import LiveTrial
from server.bot.view import View
from study.metrics import DEFAULT_PAUSE_S, trial_metrics

SAMPLE_S = 1 / 60
"""The page's input period (the bot sends as often)."""
SWITCH_AT_S = 1.5
"""From this time on the hands want the second mode (after MIN_MODE_S in the first)."""
NEXT_PHASE_AT_S = 3.5
"""The task's next part begins here."""
SLACK_S = 3 * SAMPLE_S
"""A pause lasts the person's, and at most this longer: the driver's own samples (a pause
starts at a sample and ends at the first one after it; the press is a sample, and so is
taking the new mode in)."""
PERSON = Person(reaction_s=0.3, switch_pause_s=0.4, phase_pause_s=0.7, noise=0.0)
"""Without noise, so that what the stick reads is what the driver meant."""


class _Policy:
    """The same motion throughout; its phase is "reach", then "grasp" from NEXT_PHASE_AT_S."""

    def reset(self, scene) -> None:
        pass

    def command(self, observation) -> TaskCommand:
        phase = "reach" if observation.t_s < NEXT_PHASE_AT_S else "grasp"
        return TaskCommand(np.zeros(3), np.zeros(3), 0.0, phase)


class _Hands(Hands):
    """Two modes; the second wanted from SWITCH_AT_S. Forward in the first, right in the
    second; the first sets a position (as Point and Go's rotation does) when asked."""

    def __init__(self, first_holds_position: bool = False) -> None:
        super().__init__(("first", "second"))
        self.first_holds_position = first_holds_position

    def wanted_mode(self, mode: str, command: TaskCommand, tool: Tool) -> str:
        return "second" if tool.t_s >= SWITCH_AT_S else "first"

    def stick(self, mode: str, command: TaskCommand, tool: Tool):
        return (0.0, 1.0, 0.0) if mode == "first" else (1.0, 0.0, 0.0)

    def holds_position(self, mode: str) -> bool:
        return self.first_holds_position and mode == "first"


def _drive(person: Person, hands: _Hands, seconds: float = 5.0) -> list[dict]:
    """The driver's samples as the study logs ticks: the mode changes at a press."""
    driver = Driver(_Policy(), hands, person, Hand(person, np.random.default_rng(0)))  # type: ignore[arg-type]

    def seen(t: float):
        return SimpleNamespace(t_s=t, scene=None), Tool(
            np.zeros(3), np.eye(3), np.zeros(3), np.zeros(7), t_s=t
        )

    driver.start(*seen(0.0), mode="first", gripper=0.0)
    mode, records = "first", []
    for i in range(round(seconds / SAMPLE_S)):
        t = i * SAMPLE_S
        stick, buttons = driver.act(*seen(t))
        if "mode" in buttons:
            mode = "second" if mode == "first" else "first"
        records.append(
            {
                "t": t,
                "mode": mode,
                "axes": list(stick),
                "present": True,
                "pinch_pos": [0.0] * 3,
                "success": False,
            }
        )
        records[-1]["buttons"] = buttons
    return records


def _lasts(gap_s: float, pause_s: float) -> None:
    assert pause_s - 1e-9 <= gap_s <= pause_s + SLACK_S + 1e-9, (
        gap_s,
        pause_s,
    )  # 1e-9: the samples' float times


def _moving(record: dict) -> bool:
    return any(record["axes"])


def _press_index(records: list[dict]) -> int:
    (press,) = [i for i, record in enumerate(records) if "mode" in record["buttons"]]
    return press


def test_a_switch_is_the_stick_let_go_the_press_and_a_look_one_pause_as_the_study_counts():
    records = _drive(PERSON, _Hands())
    press = _press_index(records)
    pressed_at = records[press]["t"]
    let_go_at = records[max(i for i in range(press) if _moving(records[i])) + 1]["t"]
    assert SWITCH_AT_S > MIN_MODE_S
    assert let_go_at == pytest.approx(SWITCH_AT_S, abs=SAMPLE_S), "let go once the other mode is wanted"
    first_input = next(i for i in range(press + 1, len(records)) if _moving(records[i]))
    # the stick at neutral for the switch pause before the press, and again after it
    _lasts(pressed_at - let_go_at, PERSON.switch_pause_s)
    _lasts(records[first_input]["t"] - pressed_at, PERSON.switch_pause_s)
    assert records[first_input]["axes"] == [1.0, 0.0, 0.0], "the new mode's stick"
    # and then the next part of the task, after a look at the scene
    resumed = next(r for r in records if r["t"] >= NEXT_PHASE_AT_S and _moving(r))
    _lasts(resumed["t"] - NEXT_PHASE_AT_S, PERSON.phase_pause_s)

    metrics = trial_metrics(records, DEFAULT_PAUSE_S)
    assert metrics.mode_switches == 1
    assert metrics.pauses == 2, "the switch's let-go and look are one neutral run; the phase's look another"


def test_a_steady_person_switches_without_a_pause_the_study_counts():
    """Person.steady: the policy through the stick only. Its switch lets go only for the
    driver's own samples (four, 67 ms: the let-go, the press, the one after it, taking
    the new mode in), under the study's 0.1 s threshold."""
    metrics = trial_metrics(_drive(Person.steady(), _Hands()), DEFAULT_PAUSE_S)
    assert (metrics.mode_switches, metrics.pauses) == (1, 0)


def test_a_mode_whose_stick_sets_a_position_is_left_with_its_tilt_held_through_the_press():
    """Let go first, the tool would go back to where the mode began before the switch
    (Point and Go's rotation, the only such mode): the press comes with the tilt still
    held, and the look after."""
    modes = ("translation", "rotation")
    held = {
        system: hands_for(system, modes, "banana").holds_position
        for system in ("png", "png-vel", "cartesian")
    }
    assert [held["png"](mode) for mode in modes] == [False, True]
    assert not any(held[system](mode) for system in ("png-vel", "cartesian") for mode in modes)
    records = _drive(PERSON, _Hands(first_holds_position=True))
    press = _press_index(records)
    assert records[press]["axes"] == [0.0, 1.0, 0.0]
    assert all(_moving(record) for record in records[:press]), "no let-go before the press"
    first_input = next(i for i in range(press + 1, len(records)) if _moving(records[i]))
    _lasts(records[first_input]["t"] - records[press]["t"], PERSON.switch_pause_s)
    assert trial_metrics(records, DEFAULT_PAUSE_S).pauses == 2


class _Follower:
    """A mirror that keeps the view it was set to."""

    complete = True

    def follow(self, view, t_s: float) -> None:
        self.view = view


def test_the_person_acts_on_what_the_view_showed_a_reaction_time_ago(monkeypatch):
    now = 1000.0
    monkeypatch.setattr("server.bot.trial.time", SimpleNamespace(monotonic=lambda: now))
    trial = LiveTrial(None, {"task": "banana"}, PERSON, np.random.default_rng(0))  # type: ignore[arg-type]
    trial.mirror = _Follower()  # type: ignore[assignment]
    ages = (1.0, 0.5, PERSON.reaction_s + 0.05, 0.2, 0.05)
    trial._seen = deque((now - age, View(positions={"arm": np.array([age, 0.0, 0.0])})) for age in ages)
    assert trial._look()
    assert trial.mirror.view.positions["arm"][0] == PERSON.reaction_s + 0.05, "the newest at least that old"
    assert [now - entry[0] for entry in trial._seen] == pytest.approx(ages[2:]), "kept for the next look"

    fresh = LiveTrial(None, {"task": "banana"}, PERSON, np.random.default_rng(0))  # type: ignore[arg-type]
    fresh.mirror = _Follower()  # type: ignore[assignment]
    assert not fresh._look(), "nothing seen yet"
    fresh._seen = deque([(now - 0.1, {"arm": np.zeros(3)}, {})])
    assert fresh._look(), "until something is a reaction time old, the oldest seen"
