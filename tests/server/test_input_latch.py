"""The input latch between the websocket and the control loop."""

from controllers import JoystickSample
from server.live.input_latch import InputLatch

TIMEOUT_S = 0.25


def test_no_input_yet_is_nobody_at_the_stick():
    latch = InputLatch(TIMEOUT_S)
    assert latch.stale(0.0)
    assert latch.take(0.0) == JoystickSample(present=False)


def test_the_latest_axes_hold_until_the_timeout():
    latch = InputLatch(TIMEOUT_S)
    latch.put(JoystickSample(y=0.7), now_s=1.0)
    assert latch.take(1.1).y == 0.7
    assert latch.take(1.0 + TIMEOUT_S - 1e-3).y == 0.7
    # quiet for longer than the timeout: nobody is at the stick (the tool holds)
    assert latch.take(1.0 + TIMEOUT_S + 1e-3) == JoystickSample(present=False)
    # and input coming back resumes it
    latch.put(JoystickSample(y=-0.2), now_s=2.0)
    assert latch.take(2.01).y == -0.2


def test_a_press_between_two_ticks_is_not_lost_and_counts_once():
    latch = InputLatch(TIMEOUT_S)
    latch.put(JoystickSample(), now_s=0.0)
    latch.put(JoystickSample(buttons=frozenset({"mode"})), now_s=0.001)
    latch.put(JoystickSample(), now_s=0.002)  # released before the tick
    assert latch.take(0.005).buttons == {"mode"}
    assert latch.take(0.015).buttons == frozenset()


def test_a_held_button_stays_held():
    latch = InputLatch(TIMEOUT_S)
    latch.put(JoystickSample(buttons=frozenset({"close"})), now_s=0.0)
    assert latch.take(0.01).buttons == {"close"}
    assert latch.take(0.02).buttons == {"close"}


def test_a_stall_with_a_button_held_is_not_a_second_press():
    latch = InputLatch(TIMEOUT_S)
    latch.put(JoystickSample(y=1.0, buttons=frozenset({"mode"})), now_s=0.0)
    assert latch.take(0.01).buttons == {"mode"}
    stalled = latch.take(0.5)  # quiet for twice the timeout
    assert (stalled.x, stalled.y, stalled.twist) == (0.0, 0.0, 0.0), "the stick is released"
    assert not stalled.present
    assert stalled.buttons == {"mode"}, "the button is not: no release, so no new press"
    latch.put(JoystickSample(y=1.0, buttons=frozenset({"mode"})), now_s=0.6)
    assert latch.take(0.61).buttons == {"mode"}


def _presses(samples, button="mode"):
    """How many presses a control system counts in these ticks' samples: the ticks
    where the button appears (controllers/system.py, and a trial log's replay)."""
    held = [button in sample.buttons for sample in samples]
    return sum(now and not before for before, now in zip([False, *held], held, strict=False))


def test_a_button_released_and_pressed_again_between_two_ticks_is_a_press():
    """Held at a tick, released and pressed again before the next (a starved page
    sends rarely): given as released for that tick and pressed at the next, where a
    system counts it; handed over as held, it was no press at all."""
    latch = InputLatch(TIMEOUT_S)
    latch.put(JoystickSample(y=0.5, buttons=frozenset({"mode"})), now_s=0.0)
    taken = [latch.take(0.01)]
    latch.put(JoystickSample(y=0.5), now_s=0.012)
    latch.put(JoystickSample(y=0.5, buttons=frozenset({"mode"})), now_s=0.014)
    taken += [latch.take(now) for now in (0.02, 0.03, 0.04)]
    assert [sample.buttons for sample in taken] == [{"mode"}, set(), {"mode"}, {"mode"}]
    assert _presses(taken) == 2
    assert all(sample.y == 0.5 for sample in taken), "the stick as it is, on every tick"


def test_a_press_again_merged_on_the_way_is_a_press_too():
    """The web server merges the release and the new press into one hand-over
    (server/live/pending_input.py): the latch still gives the release first."""
    latch = InputLatch(TIMEOUT_S)
    latch.put(JoystickSample(buttons=frozenset({"mode"})), now_s=0.0, pressed=frozenset({"mode"}))
    taken = [latch.take(0.01), latch.take(0.02)]
    latch.put(JoystickSample(buttons=frozenset({"mode"})), now_s=0.025, pressed=frozenset({"mode"}))
    taken += [latch.take(0.03), latch.take(0.04), latch.take(0.05)]
    assert _presses(taken) == 2
