"""`drive`'s input lines are read as strictly as the websocket's messages."""

import pytest

from server.drive import InputError, joystick_stream, parse_inputs


@pytest.mark.parametrize(
    ("line", "problem"),
    [
        ('{"t": 0, "axes": ["0.5", "0", "0"]}', "axes.0: Input should be a valid number"),
        ('{"t": 0, "axes": [true, false, true]}', "axes.0: Input should be a valid number"),
        ('{"t": "1", "axes": [0, 0, 0]}', "t: Input should be a valid number"),
        ('{"t": false}', "t: Input should be a valid number"),
        ('{"t": 0, "axes": [0, NaN, 0]}', "axes.1: Input should be a finite number"),
    ],
)
def test_numbers_must_be_numbers(line, problem):
    with pytest.raises(InputError, match=r"input line 2: ") as refused:
        parse_inputs(['{"t": 0}', line])
    assert problem in str(refused.value)


def test_integers_are_numbers():
    (line,) = parse_inputs(['{"t": 1, "axes": [0, 1, -1]}'])
    assert line.axes == (0.0, 1.0, -1.0)


def test_presence_is_a_json_boolean_and_holds_until_the_next_line():
    lines = parse_inputs(['{"t": 0, "axes": [0, 1, 0], "present": false}', '{"t": 0.02, "axes": [0, 1, 0]}'])
    samples = list(joystick_stream(lines, 0.01, 4))
    assert [s.present for s in samples] == [False, False, True, True]
    assert all(s.y == 1.0 for s in samples)
    with pytest.raises(InputError, match=r"input line 1: present: Input should be a valid boolean"):
        parse_inputs(['{"t": 0, "present": 0}'])
