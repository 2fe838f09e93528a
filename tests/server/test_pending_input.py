"""Input merged between hand-overs: the latest stick, every press, the newest stamp."""

from controllers import JoystickSample
from server.live.input_latch import InputLatch
from server.live.pending_input import PendingInput

MODE = frozenset({"mode"})


def test_nothing_new_is_nothing_to_hand_over():
    pending = PendingInput()
    assert pending.take() is None
    pending.put(JoystickSample(y=0.5), 1.0)
    assert pending.take() is not None
    assert pending.take() is None


def test_a_burst_hands_over_the_latest_axes_with_the_newest_arrival():
    pending = PendingInput()
    for i in range(100):
        pending.put(JoystickSample(x=i / 100), 1.0 + i * 1e-4)
    hand_over = pending.take()
    assert hand_over.sample == JoystickSample(x=0.99)
    assert hand_over.arrival_s == 1.0 + 99e-4
    assert hand_over.changed_s == hand_over.arrival_s, "the latest sample is the newest message"


def test_the_latest_sample_keeps_when_it_first_arrived():
    """The input-to-view latency runs from when the stick moved, not from the last
    repeat of the same sample."""
    pending = PendingInput()
    pending.put(JoystickSample(), 1.0)
    pending.put(JoystickSample(y=1.0), 1.1)
    pending.put(JoystickSample(y=1.0), 1.2)
    hand_over = pending.take()
    assert (hand_over.changed_s, hand_over.arrival_s) == (1.1, 1.2)


def test_a_press_released_before_the_hand_over_is_still_a_press():
    pending = PendingInput()
    pending.put(JoystickSample(buttons=MODE), 1.0)
    pending.put(JoystickSample(), 1.01)
    hand_over = pending.take()
    assert hand_over.sample.buttons == frozenset()
    assert hand_over.pressed == MODE
    latch = InputLatch(timeout_s=0.15)
    latch.put(hand_over.sample, hand_over.arrival_s, hand_over.pressed, hand_over.changed_s)
    assert latch.take(1.02).buttons == MODE, "the control loop sees the press"
    assert latch.take(1.03).buttons == frozenset(), "once"


def test_a_held_button_is_pressed_once_across_hand_overs():
    pending = PendingInput()
    pending.put(JoystickSample(buttons=MODE), 1.0)
    assert pending.take().pressed == MODE
    pending.put(JoystickSample(buttons=MODE), 1.1)
    assert pending.take().pressed == frozenset(), "still held: no new press"


def test_a_release_and_a_new_press_between_hand_overs_is_a_press():
    pending = PendingInput()
    pending.put(JoystickSample(buttons=MODE), 1.0)
    pending.take()
    pending.put(JoystickSample(), 1.01)  # released
    pending.put(JoystickSample(buttons=MODE), 1.02)  # and pressed again
    hand_over = pending.take()
    assert (hand_over.sample.buttons, hand_over.pressed) == (MODE, MODE)
