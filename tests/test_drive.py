"""`pointandgo drive`: JSON lines in, one JSON line per control tick out."""

import json

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from controllers import Kinematics
from server.cli import app
from tests.driving import angle_deg

runner = CliRunner()
FIELDS = {"t", "mode", "mode_switches", "q", "pinch_pos", "pinch_quat", "flange_pos", "wrist_center"}
FIELDS |= {"x2", "z3", "gripper", "success", "progress"}


def drive(*arguments, inputs=None):
    result = runner.invoke(app, ["drive", *arguments], input=inputs)
    return result, [json.loads(line) for line in result.stdout.splitlines() if line.startswith("{")]


def lines(*objects):
    return "".join(json.dumps(o) + "\n" for o in objects)


@pytest.fixture(scope="module")
def forward_then_switch():
    inputs = lines(
        {"t": 0.0, "axes": [0, 1, 0]},
        {"t": 0.5, "axes": [0, 0, 0], "buttons": ["mode"]},
        {"t": 0.73, "buttons": ["mode", "close"]},
    )
    result, out = drive(
        "--scene", "banana", "--system", "png", "--inputs", "-", "--duration", "1.2", inputs=inputs
    )
    assert result.exit_code == 0, result.output
    return out


def test_one_line_per_tick_with_every_field(forward_then_switch):
    out = forward_then_switch
    assert len(out) == 121  # the start, then 1.2 s at 100 Hz
    assert all(set(line) >= FIELDS for line in out)
    np.testing.assert_allclose([line["t"] for line in out], np.arange(121) * 0.01, atol=1e-9)


def test_poses_agree_with_the_kinematics(forward_then_switch):
    kinematics = Kinematics()
    for line in forward_then_switch[::20]:
        kinematics.update(np.array(line["q"]))
        np.testing.assert_allclose(line["pinch_pos"], kinematics.position("pinch"), atol=1e-9)
        np.testing.assert_allclose(line["flange_pos"], kinematics.position("flange"), atol=1e-9)
        np.testing.assert_allclose(line["wrist_center"], kinematics.position("wrist_center"), atol=1e-9)
        w, x, y, z = line["pinch_quat"]
        rot = pin.Quaternion(w, x, y, z).toRotationMatrix()
        np.testing.assert_allclose(rot, kinematics.rotation("pinch"), atol=1e-9)
        assert np.linalg.norm(line["x2"]) == pytest.approx(1.0)
        assert np.linalg.norm(line["z3"]) == pytest.approx(1.0)
        assert line["z3"][2] == 0.0


def test_axes_hold_until_the_next_line_and_buttons_press_once(forward_then_switch):
    out = forward_then_switch
    moved = np.linalg.norm(np.subtract(out[50]["pinch_pos"], out[0]["pinch_pos"]))
    assert moved > 0.03, "forward held for 0.5 s"
    # the mode press at t = 0.5 lands in the tick from 0.5 to 0.51, the next at 0.73
    assert [line["mode_switches"] for line in out[50:53]] == [0, 1, 1]
    assert out[73]["mode"] == "rotation"
    assert out[74]["mode"] == "translation"
    assert out[-1]["mode_switches"] == 2
    assert out[-1]["gripper"] > 0.5, "close was pressed"


def test_cartesian_reports_x2_and_z3_too():
    result, out = drive("--scene", "cabinet", "--system", "cartesian", "--duration", "0.05", "--no-noise")
    assert result.exit_code == 0
    assert out[0]["z3"] == pytest.approx([1.0, 0.0, 0.0], abs=1e-3), "home points forward"
    assert len(out[0]["x2"]) == 3


def test_same_seed_same_run():
    arguments = ("--scene", "translation", "--system", "png-vel", "--seed", "9", "--duration", "0.3")
    inputs = lines({"t": 0.0, "axes": [0.3, 0.8, -0.2]})
    assert (
        drive(*arguments, "--inputs", "-", inputs=inputs)[1]
        == drive(*arguments, "--inputs", "-", inputs=inputs)[1]
    )


@pytest.mark.parametrize("system", ["cartesian", "png", "png-vel"])
@pytest.mark.parametrize("stick", [[0, 1, 0], [1, 0, 0], [0, 0, -1]], ids=["y", "x", "twist"])
def test_drive_holds_the_speed_cap_and_stops_on_a_release(system, stick):
    """Issue 8: 0.106-0.113 m/s against the 0.100 cap as each motion started (pinch
    displacement over each tick); issue 9: Point and Go's sweep coasted 12.6 mm after
    a release. Within 3 % of the cap on every tick (measured: 0.5 %) and at most
    6 mm after the release (measured: 1.7 mm), as the issue requires."""
    inputs = lines({"t": 0.0, "axes": stick}, {"t": 0.6, "axes": [0, 0, 0]})
    result, out = drive(
        "--scene",
        "banana",
        "--system",
        system,
        "--seed",
        "2",
        "--inputs",
        "-",
        "--duration",
        "1.0",
        inputs=inputs,
    )
    assert result.exit_code == 0, result.output
    path = np.array([line["pinch_pos"] for line in out])
    speeds = np.linalg.norm(np.diff(path, axis=0), axis=1) / 0.01
    assert speeds.max() <= 0.100 * 1.03
    assert speeds[20:60].min() >= 0.100 * 0.97, "full stick is full speed"
    after_release = np.linalg.norm(path[60:] - path[60], axis=1)  # out[60]: t = 0.6, the release
    assert after_release.max() <= 0.006


@pytest.mark.parametrize(
    ("inputs", "message"),
    [
        (lines({"t": 0, "axes": [0, 1.5, 0]}), "input line 1: axes.1"),
        (lines({"t": 0}, {"t": 1, "axes": [0, 0]}), "input line 2: axes"),
        (lines({"t": 0.5}, {"t": 0.2}), "input line 2: t 0.2 is before"),
        (lines({"t": 0, "buttons": ["fire"]}), "input line 1: buttons.0"),
        (lines({"t": 0, "extra": 1}), "input line 1: line: has a field that is not allowed"),
        ("{not json\n", "input line 1"),
        (lines({"t": float("nan")}), "input line 1: t"),
    ],
)
def test_bad_input_is_refused_before_anything_runs(inputs, message):
    result, out = drive("--scene", "banana", "--system", "png", "--inputs", "-", inputs=inputs)
    assert result.exit_code == 2
    assert message in result.output
    assert out == []


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--scene", "kitchen", "--system", "png"], "valid scenes"),
        (["--scene", "banana", "--system", "pgn"], "valid systems: cartesian, png, png-vel, scl"),
        (["--scene", "rotation", "--system", "scl"], "only in the scenes banana, cereal, cabinet, practice"),
        (["--scene", "banana", "--system", "scl", "--modes", "translation"], "scl has no modes to restrict"),
        (["--scene", "banana", "--system", "png", "--modes", "rotation,spin"], "modes must be"),
        (["--scene", "banana", "--system", "png", "--duration", "-1"], "duration must be"),
    ],
)
def test_bad_options_are_refused(arguments, message):
    result, out = drive(*arguments)
    assert result.exit_code == 2
    assert message in result.output
    assert out == []


def test_scl_drives_the_banana_task_in_its_one_mode_within_the_cap():
    """`drive --system scl --scene banana` runs: the stick moves the arm, the mode
    button does nothing, and the pinch keeps within the 0.10 m/s cap (3 %, as every
    system's measured speed, tests/controllers/test_contract.py)."""
    inputs = lines({"t": 0.0, "axes": [0, 1, 0], "buttons": ["mode"]}, {"t": 0.3, "axes": [-1, 0, 0]})
    result, out = drive(
        "--scene", "banana", "--system", "scl", "--inputs", "-", "--duration", "0.6", inputs=inputs
    )
    assert result.exit_code == 0, result.output
    assert {(line["mode"], line["mode_switches"]) for line in out} == {("scl", 0)}
    pinch = np.array([line["pinch_pos"] for line in out])
    speeds = np.linalg.norm(np.diff(pinch, axis=0), axis=1) / 0.01
    assert speeds.max() <= 0.10 * 1.03
    assert np.linalg.norm(pinch[-1] - pinch[0]) > 0.01, "the stick moved the arm"


def test_translation_only_ablation():
    inputs = lines({"t": 0.0, "buttons": ["mode"]}, {"t": 0.1, "axes": [0, 0, 1]})
    result, out = drive(
        "--scene",
        "translation",
        "--system",
        "png",
        "--modes",
        "translation",
        "--inputs",
        "-",
        "--duration",
        "0.5",
        inputs=inputs,
    )
    assert result.exit_code == 0
    assert {line["mode"] for line in out} == {"translation"}
    assert out[-1]["mode_switches"] == 0
    assert out[-1]["pinch_pos"][2] > out[0]["pinch_pos"][2] + 0.01


@pytest.mark.parametrize("system", ["cartesian", "png", "png-vel"])
def test_close_then_open_opens_the_gripper_again(system):
    """The newcomer's walk: close at 0 s, open at 2 s (the fingers used to stay shut)."""
    inputs = lines({"t": 0.0, "buttons": ["close"]}, {"t": 1.0, "buttons": ["open"]})
    result, out = drive(
        "--scene", "banana", "--system", system, "--inputs", "-", "--duration", "1.5", inputs=inputs
    )
    assert result.exit_code == 0, result.output
    assert out[100]["gripper"] > 0.99, "closed on nothing"
    assert out[-1]["gripper"] < 0.01, "open 0.5 s later (the fingers open in 0.3 s)"


def test_the_rotation_trial_keeps_its_laser_pointer():
    """A trial that starts holding something starts with the gripper closed on it."""
    result, out = drive("--scene", "rotation", "--system", "png", "--duration", "1.0", "--seed", "2")
    assert result.exit_code == 0, result.output
    assert min(line["gripper"] for line in out) > 0.99
    assert all(line["progress"]["dot_on_board"] for line in out)


def _z1(line):
    w, x, y, z = line["pinch_quat"]
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


@pytest.mark.parametrize("system", ["cartesian", "png", "png-vel"])
def test_a_tilt_held_through_a_mode_switch_moves_nothing_until_the_stick_is_back_at_neutral(system):
    """Issue 18: a tip made in rotation mode is kept by pressing mode while still
    holding the tilt (the paper: "exiting rotation mode sets the new orientation"),
    and the held tilt then drove translation at once: the gripper jumped about 5 cm.
    The new mode ignores the stick until it has been at neutral: the pinch holds
    (within the 2.5 mm stop of a release) and the tip is kept (within 1 degree: the
    turn's stop), until neutral, and a new tilt then moves it."""
    inputs = lines(
        {"t": 0.0, "buttons": ["mode"]},  # rotation
        {"t": 0.1, "axes": [0, 0.6, 0]},  # tip the gripper
        {"t": 0.8, "axes": [0, 0.6, 0], "buttons": ["mode"]},  # translation, the tilt still held
        {"t": 1.2, "axes": [0, 0, 0]},  # back at neutral
        {"t": 1.3, "axes": [0, 1, 0]},  # a new tilt
    )
    arguments = ("--scene", "banana", "--system", system, "--seed", "2", "--duration", "1.7")
    result, out = drive(*arguments, "--inputs", "-", inputs=inputs)
    assert result.exit_code == 0, result.output
    assert [out[k]["mode"] for k in (80, 81)] == ["rotation", "translation"]  # out[k]: at t = k x 10 ms
    switched = out[80]
    assert angle_deg(_z1(switched), _z1(out[1])) > 10.0, "tipped in rotation mode"
    for line in out[81:131]:  # the tilt held, then neutral
        assert np.linalg.norm(np.subtract(line["pinch_pos"], switched["pinch_pos"])) < 0.0025
        assert angle_deg(_z1(line), _z1(switched)) < 1.0, "the tip is kept"
    moved = np.linalg.norm(np.subtract(out[-1]["pinch_pos"], out[130]["pinch_pos"]))
    assert moved > 0.025, "a new tilt after neutral moves it (0.1 m/s for 0.4 s, from rest)"
