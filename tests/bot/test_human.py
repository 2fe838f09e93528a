"""The simulated person's hand (server/bot/human.py) and the bot's link parsing."""

import math

import numpy as np
import pytest
import typer

from server.bot.human import AIM_SD_RAD, Hand, Person
from server.bot.participant import DEAD_ZONE
from server.commands.bot import split_link
from study.storage.tables import DEFAULT_DEAD_ZONE


def _spread(stick, seed=0, samples=3000):
    person = Person(reaction_s=0.3, switch_pause_s=0.3, phase_pause_s=0.5, noise=0.06)
    hand = Hand(person, np.random.default_rng(seed))
    hand.new_movement()
    held = np.array([hand.hold(stick, 1 / 60) for _ in range(samples)])
    return held, np.linalg.norm(held - np.mean(held, axis=0), axis=1).mean()


def test_a_stick_let_go_is_at_rest_and_noise_grows_with_the_deflection():
    person = Person.draw(np.random.default_rng(4))
    hand = Hand(person, np.random.default_rng(4))
    assert all(hand.hold((0.0, 0.0, 0.0), 1 / 60) == (0.0, 0.0, 0.0) for _ in range(100))
    _, small = _spread((0.1, 0.0, 0.0))
    _, large = _spread((0.8, 0.0, 0.0))
    assert 5 * small < large  # 8 times the deflection: about 8 times the spread
    held, _ = _spread((0.8, 0.0, 0.0))
    assert np.abs(held).max() <= 1.0


def test_the_same_seed_is_the_same_person_and_hand():
    assert Person.draw(np.random.default_rng(9)) == Person.draw(np.random.default_rng(9))
    first, _ = _spread((0.5, 0.5, 0.0), seed=3, samples=50)
    again, _ = _spread((0.5, 0.5, 0.0), seed=3, samples=50)
    np.testing.assert_array_equal(first, again)


def test_a_participants_link_or_a_bare_token():
    assert split_link("https://study.example/p/AbC-_1", None) == ("https://study.example", "AbC-_1")
    assert split_link("http://127.0.0.1:8000/p/tok/", "http://x:1") == ("http://x:1", "tok")
    assert split_link("tok", None) == ("http://127.0.0.1:8000", "tok")
    for bad in ("", "a/b", "https://study.example/admin"):
        with pytest.raises(typer.BadParameter):
            split_link(bad, None)


def test_the_bots_dead_zone_is_the_one_its_trials_record():
    """The bot's joystick check keeps the participant's dead zone, which each trial
    records: it is the one the bot's stick has."""
    assert DEAD_ZONE == DEFAULT_DEAD_ZONE


def test_the_stick_is_read_through_the_dead_zone_as_the_page_reads_it():
    """A person who knows the stick pushes it past the dead zone by what they mean of the
    rest (the page rescales the rest to the whole range): a steady hand sends what it
    means. An axis they do not push sends nothing while its drift stays inside the dead
    zone, and almost always something without one."""
    steady = Hand(Person.steady(), np.random.default_rng(0), dead_zone=DEAD_ZONE)
    for meant in ((0.3, 0.0, 0.0), (-0.05, 1.0, 0.5)):
        assert steady.hold(meant, 1 / 60) == pytest.approx(meant)
    person = Person(reaction_s=0.3, switch_pause_s=0.3, phase_pause_s=0.5, noise=0.06)
    sideways = {}
    for dead_zone in (DEAD_ZONE, 0.0):
        hand = Hand(person, np.random.default_rng(1), dead_zone=dead_zone)
        hand.new_movement()
        held = np.array([hand.hold((0.0, 0.8, 0.0), 1 / 60) for _ in range(3000)])
        sideways[dead_zone] = np.mean(held[:, 2] != 0.0)  # the twist, not pushed
    assert sideways[DEAD_ZONE] < 0.1
    assert sideways[0.0] > 0.9


def test_a_movements_aim_error_holds_for_the_movement_and_is_drawn_anew_for_the_next():
    """human.py: each movement's direction is off by a few degrees (AIM_SD_RAD), the same
    for the whole movement, and corrected in the next; a steady hand has none."""
    person = Person(reaction_s=0.3, switch_pause_s=0.3, phase_pause_s=0.5, noise=1e-9)  # drift: none to see
    hand = Hand(person, np.random.default_rng(2))

    def heading(stick) -> float:
        x, y, _ = hand.hold(stick, 1 / 60)
        return math.atan2(x, y)  # from straight ahead, to the right

    errors = []
    for _ in range(2000):
        hand.new_movement()
        first = heading((0.0, 0.8, 0.0))
        assert [heading((0.0, 0.8, 0.0)) for _ in range(5)] == pytest.approx([first] * 5, abs=1e-6)
        assert heading((0.8, 0.0, 0.0)) - math.pi / 2 == pytest.approx(first, abs=1e-6), "one error, any way"
        errors.append(first)
    assert np.mean(errors) == pytest.approx(0.0, abs=0.01)
    assert np.std(errors) == pytest.approx(AIM_SD_RAD, rel=0.05)
    steady = Hand(Person.steady(), np.random.default_rng(2))
    steady.new_movement()
    assert steady.hold((0.0, 0.8, 0.0), 1 / 60) == (0.0, 0.8, 0.0)
