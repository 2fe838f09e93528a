"""The participant who sees only the HUD (server/bot/wander.py): the stick tried
without aim, with the pauses and presses a person at a stick makes."""

import itertools

import numpy as np

from server.bot.human import Hand, Person
from server.bot.wander import Wander

DT_S = 1 / 60
PAUSE_S = 0.1
"""The paper's pause: the stick at neutral for at least 0.1 s."""


def _samples(seed, seconds=600.0, gripper_closed=False):
    person = Person(reaction_s=0.3, switch_pause_s=0.3, phase_pause_s=0.5, noise=0.06)
    rng = np.random.default_rng(seed)
    wander = Wander(rng, Hand(person, rng, dead_zone=0.05))
    return [wander.act(i * DT_S, DT_S, gripper_closed) for i in range(int(seconds / DT_S))]


def test_between_two_directions_the_stick_rests_for_a_pause_and_buttons_come_only_then():
    samples = _samples(seed=1)
    sticks = [stick for stick, _ in samples]
    assert all(max(abs(v) for v in stick) <= 1.0 for stick in sticks)
    runs = [
        (moving, len(list(group)))
        for moving, group in itertools.groupby(s != (0.0, 0.0, 0.0) for s in sticks)
    ]
    rests = [n for moving, n in runs[1:-1] if not moving]  # those between two held directions
    assert len(rests) > 200  # ten minutes of it: a direction about every 1.6 s
    assert min(rests) * DT_S >= PAUSE_S - 1e-9
    pressed = [(stick, buttons) for stick, buttons in samples if buttons]
    assert all(stick == (0.0, 0.0, 0.0) for stick, _ in pressed)  # a press with the stick let go
    names = [button for _, buttons in pressed for button in buttons]
    assert set(names) == {"mode", "close"}  # the gripper open: its button closes it
    assert names.count("mode") > names.count("close")
    # the stick goes every way: all four quadrants and the twist
    tilts = np.array([s[:2] for s in sticks if s[2] == 0.0 and s != (0.0, 0.0, 0.0)])
    assert {(bool(x > 0), bool(y > 0)) for x, y in tilts} == {
        (a, b) for a in (True, False) for b in (True, False)
    }
    assert any(s[0] == s[1] == 0.0 and s[2] != 0.0 for s in sticks)


def test_a_closed_gripper_is_opened_and_the_same_seed_tries_the_same():
    names = {b for _, buttons in _samples(seed=2, gripper_closed=True) for b in buttons}
    assert names == {"mode", "open"}
    assert _samples(seed=3, seconds=30.0) == _samples(seed=3, seconds=30.0)
    assert _samples(seed=3, seconds=30.0) != _samples(seed=4, seconds=30.0)
