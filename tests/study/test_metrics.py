"""A trial's metrics against the reference's definitions, on logs with known answers."""

import json

import pytest
from typer.testing import CliRunner

from scenes.tasks.rotation import DWELL_S, TARGET_RADIUS_M
from server.cli import app
from study.metrics import ROTATION_TARGET_RADIUS_M, MetricsError, trial_metrics

DT = 0.01
runner = CliRunner()


def log(*segments, mode="translation", success_at=None):
    """Tick records at 100 Hz from (seconds, axes[, mode]) segments, the pinch moving
    1 mm a tick along x whenever an axis is off neutral; the start record first. Axes
    STALL are a stall: no input present, axes 0 (server/live/input_latch.py)."""
    start = {"t": 0.0, "mode": mode, "axes": [0, 0, 0], "present": True, "pinch_pos": [0.0, 0.0, 0.0]}
    records = [{**start, "success": False}]
    x = 0.0
    for seconds, axes, *rest in segments:
        mode = rest[0] if rest else mode
        present = axes is not STALL
        for _ in range(round(seconds / DT)):
            x += 0.001 if present and any(axes) else 0.0
            t = round(len(records) * DT, 6)
            done = success_at is not None and t >= success_at - 1e-9
            records.append(
                {
                    "t": t,
                    "mode": mode,
                    "axes": list(axes) if present else [0, 0, 0],
                    "present": present,
                    "pinch_pos": [x, 0, 0],
                    "success": done,
                }
            )
    return records


PUSH, REST, STALL = [0, 1, 0], [0, 0, 0], None


def test_completion_time_runs_to_the_first_success_else_to_the_end():
    assert trial_metrics(log((2.0, PUSH))).completion_time_s == pytest.approx(2.0)
    done = trial_metrics(log((2.0, PUSH), success_at=1.25))
    assert done.completion_time_s == pytest.approx(1.25)
    assert done.success
    assert not trial_metrics(log((2.0, PUSH))).success


def test_a_pause_is_neutral_for_the_threshold_between_two_inputs():
    records = log((0.5, REST), (1.0, PUSH), (0.15, REST), (1.0, PUSH), (0.05, REST), (1.0, PUSH), (2.0, REST))
    # before the first input and after the last do not count; 50 ms is under 100 ms
    assert trial_metrics(records).pauses == 1
    assert trial_metrics(records, pause_threshold_s=0.05).pauses == 2
    assert trial_metrics(records, pause_threshold_s=0.2).pauses == 0


def test_exactly_the_threshold_is_a_pause():
    assert trial_metrics(log((0.3, PUSH), (0.10, REST), (0.3, PUSH))).pauses == 1
    assert trial_metrics(log((0.3, PUSH), (0.09, REST), (0.3, PUSH))).pauses == 0


def test_a_neutral_span_of_the_threshold_is_a_pause_when_its_float_length_falls_just_below():
    """Neutral from the last push at t 0.20 to t 0.30: 0.30 - 0.20 is 0.09999999999999998
    in float64, a tenth of a second all the same (0.40 - 0.30, above, is 0.10000000000000003)."""
    records = log((0.2, PUSH), (0.1, REST), (0.3, PUSH))
    last_push = max(r["t"] for r in records if any(r["axes"]) and r["t"] < 0.25)
    last_rest = max(r["t"] for r in records if not any(r["axes"]) and r["t"] < 0.35)
    assert (last_push, last_rest) == (0.2, 0.3)
    assert last_rest - last_push < 0.1, "the span this test is about: just below in floating point"
    assert trial_metrics(records, pause_threshold_s=0.1).pauses == 1


def test_a_neutral_span_exactly_the_threshold_in_floating_point_is_a_pause():
    """Neutral from t 1.0 to t 1.5 at a 0.5 s threshold: 1.5 - 1.0 is exactly 0.5, so a
    count with > instead of >= would leave it out; one tick shorter is no pause."""
    exact = log((1.0, PUSH), (0.5, REST), (0.3, PUSH))
    assert trial_metrics(exact, pause_threshold_s=0.5).pauses == 1
    assert trial_metrics(log((1.0, PUSH), (0.49, REST), (0.3, PUSH)), pause_threshold_s=0.5).pauses == 0


def test_any_axis_off_neutral_is_input():
    twist, sideways = [0, 0, -0.2], [0.3, 0, 0]
    assert trial_metrics(log((0.3, twist), (0.2, REST), (0.3, sideways))).pauses == 1


def test_a_stick_held_through_a_stall_makes_no_pause():
    """Input that stops arriving for 0.3 s (a starved page, a bad connection) gives
    ticks with no input present and axes 0: nobody released the stick."""
    assert trial_metrics(log((1.0, PUSH), (0.3, STALL), (1.0, PUSH))).pauses == 0


def test_a_release_to_neutral_for_0_3_s_is_one_pause():
    assert trial_metrics(log((1.0, PUSH), (0.3, REST), (1.0, PUSH))).pauses == 1


def test_a_stall_inside_a_neutral_run_neither_ends_nor_lengthens_it():
    """Neutral 0.2 s, a stall, neutral 0.2 s: one pause (the stall does not split it in two),
    and only the 0.4 s seen at neutral count toward the threshold."""
    records = log((1.0, PUSH), (0.2, REST), (0.5, STALL), (0.2, REST), (1.0, PUSH))
    assert trial_metrics(records).pauses == 1
    assert trial_metrics(records, pause_threshold_s=0.4).pauses == 1
    assert trial_metrics(records, pause_threshold_s=0.41).pauses == 0, "the stall's 0.5 s are not counted"


def test_a_stall_makes_no_pause_of_a_neutral_run_too_short_without_it():
    """Stalls on either side of 50 ms at neutral: 50 ms seen, under the 100 ms threshold."""
    records = log((1.0, PUSH), (0.3, STALL), (0.05, REST), (0.3, STALL), (1.0, PUSH))
    assert trial_metrics(records).pauses == 0
    assert trial_metrics(records, pause_threshold_s=0.05).pauses == 1


def test_mode_switches_and_time_in_each_mode():
    records = log((1.0, PUSH), (0.5, REST, "rotation"), (0.25, PUSH, "translation"), (0.3, REST, "rotation"))
    metrics = trial_metrics(records)
    assert metrics.mode_switches == 3
    assert metrics.time_in_mode_s == pytest.approx({"translation": 1.25, "rotation": 0.8})
    assert sum(metrics.time_in_mode_s.values()) == pytest.approx(metrics.completion_time_s)


def test_mode_switches_stop_at_the_first_success():
    """The trial is over at its first success tick: switches after it (the participant
    still pressing while the session holds the arm) do not count, as the path does not."""
    records = log((1.0, PUSH), (0.5, PUSH, "rotation"), (0.5, REST, "translation"), success_at=1.2)
    assert trial_metrics(records).mode_switches == 1
    assert trial_metrics(records).time_in_mode_s == pytest.approx({"translation": 1.0, "rotation": 0.2})
    no_success = log((1.0, PUSH), (0.5, PUSH, "rotation"), (0.5, REST, "translation"))
    assert trial_metrics(no_success).mode_switches == 2


def test_path_length_of_the_pinch_up_to_completion():
    # 1 mm a tick while pushing: 1.5 s is 150 mm, and nothing after the success counts
    assert trial_metrics(log((1.5, PUSH), (1.0, REST))).path_length_m == pytest.approx(0.150)
    assert trial_metrics(log((1.5, PUSH), success_at=1.0)).path_length_m == pytest.approx(0.100)


def rotation_log(*segments, success_at=None):
    """Tick records at 100 Hz of the rotation task from (seconds, progress) segments: the
    laser dot's distance from the target's centre (``None``: off the board), the stick
    held toward the target throughout; the start record first, off the board."""
    off_board = {"dot_on_board": False, "dwell_s": 0.0}
    start = {"t": 0.0, "mode": "rotation", "axes": [0, 0, 0], "present": True, "pinch_pos": [0, 0, 0]}
    records = [{**start, "success": False, "progress": off_board}]
    for seconds, distance_m in segments:
        for _ in range(round(seconds / DT)):
            t = round(len(records) * DT, 6)
            on_board = {"dot_on_board": True, "dot_to_target_m": distance_m, "dwell_s": 0.0}
            records.append(
                {
                    "t": t,
                    "mode": "rotation",
                    "axes": [0.3, 0.2, 0],
                    "present": True,
                    "pinch_pos": [0, 0, 0],
                    "success": success_at is not None and t >= success_at - 1e-9,
                    "progress": off_board if distance_m is None else on_board,
                }
            )
    return records


def test_the_rotation_tasks_first_entry_is_the_first_tick_with_the_dot_inside_the_target():
    """Off the board 0.3 s, 80 mm away until t 1.0, inside (29 mm) until 1.2, out
    (50 mm) until 1.5, then held inside (10 mm) for the 1 s dwell: success at 2.51."""
    records = rotation_log((0.3, None), (0.7, 0.08), (0.2, 0.029), (0.3, 0.05), (1.2, 0.01), success_at=2.51)
    metrics = trial_metrics(records)
    assert metrics.first_target_entry_s == pytest.approx(1.01)  # the first tick of the 29 mm segment
    assert metrics.completion_time_s == pytest.approx(2.51), "the dwell is in the completion time"


def test_on_the_targets_edge_is_inside_and_one_tick_there_is_an_entry():
    edge = rotation_log((0.5, 0.08), (0.01, ROTATION_TARGET_RADIUS_M), (0.5, 0.08))
    assert trial_metrics(edge).first_target_entry_s == pytest.approx(0.51)
    assert trial_metrics(rotation_log((0.5, 0.08), (0.5, 0.0301))).first_target_entry_s is None


def test_no_first_entry_without_the_rotation_tasks_progress():
    assert trial_metrics(log((1.0, PUSH), success_at=0.5)).first_target_entry_s is None
    assert trial_metrics(rotation_log((1.0, None))).first_target_entry_s is None


def test_the_first_entry_agrees_with_the_rotation_scenes_own_dwell():
    """A png run toward the red target (the stick that rests the dot 1 mm from its
    centre, tests/server/test_trial_runner.py): the scene counts its dwell from the tick
    the dot came inside, which is the metrics' first entry; success comes DWELL_S later."""
    assert ROTATION_TARGET_RADIUS_M == TARGET_RADIUS_M
    result = runner.invoke(
        app,
        [
            *("drive", "--scene", "rotation", "--system", "png", "--modes", "rotation"),
            *("--scene-options", '{"target": "red"}', "--inputs", "-", "--duration", "3"),
        ],
        input=json.dumps({"t": 0.0, "axes": [-0.38, -0.28, 0.0]}) + "\n",
    )
    assert result.exit_code == 0, result.output
    records = [json.loads(line) for line in result.stdout.splitlines()]
    dwelling = next(r for r in records if r["progress"].get("dwell_s", 0.0) > 0.0)
    metrics = trial_metrics(records)
    assert metrics.success
    assert metrics.first_target_entry_s == pytest.approx(dwelling["t"] - dwelling["progress"]["dwell_s"])
    assert metrics.completion_time_s == pytest.approx(metrics.first_target_entry_s + DWELL_S, abs=0.011)


def test_a_bad_log_is_refused_with_the_record_named():
    with pytest.raises(MetricsError, match="no records"):
        trial_metrics([])
    records = log((0.2, PUSH))
    del records[3]["axes"]
    with pytest.raises(MetricsError, match="record 4 has no axes"):
        trial_metrics(records)
    absent = log((0.2, PUSH))
    del absent[2]["present"]
    with pytest.raises(MetricsError, match="record 3 has no present"):
        trial_metrics(absent)  # without it, a stall would read as a neutral stick
    backwards = log((0.2, PUSH))
    backwards[5]["t"] = 0.0
    with pytest.raises(MetricsError, match="record 6"):
        trial_metrics(backwards)
    with pytest.raises(MetricsError, match="pause threshold"):
        trial_metrics(log((0.2, PUSH)), pause_threshold_s=0.0)


def _drive(inputs, *arguments):
    lines = "".join(json.dumps(o) + "\n" for o in inputs)
    result = runner.invoke(
        app, ["drive", "--scene", "banana", "--system", "png", "--inputs", "-", *arguments], input=lines
    )
    assert result.exit_code == 0, result.output
    return result.stdout


def test_metrics_of_a_drive_run():
    """Push 1 s, rest 0.3 s, switch mode, push 0.5 s, rest to the end at 2.5 s."""
    drive_out = _drive(
        [
            {"t": 0.0, "axes": [0, 1, 0]},
            {"t": 1.0, "axes": [0, 0, 0]},
            {"t": 1.3, "axes": [0, 1, 0], "buttons": ["mode"]},
            {"t": 1.8, "axes": [0, 0, 0]},
        ],
        "--duration",
        "2.5",
    )
    records = [json.loads(line) for line in drive_out.splitlines()]
    assert records[1]["axes"] == [0, 1, 0], "each record carries the sample its tick took"
    assert records[131]["buttons"] == ["mode"]
    result = runner.invoke(app, ["metrics"], input=drive_out)
    assert result.exit_code == 0, result.output
    metrics = json.loads(result.stdout)
    assert set(metrics) == {
        "completion_time_s",
        "mode_switches",
        "pauses",
        "path_length_m",
        "time_in_mode_s",
        "success",
        "first_target_entry_s",
    }
    assert metrics["completion_time_s"] == pytest.approx(2.5)
    assert metrics["mode_switches"] == 1
    assert metrics["pauses"] == 1, "the 0.3 s rest between the two pushes"
    assert metrics["time_in_mode_s"] == pytest.approx({"translation": 1.3, "rotation": 1.2})
    # 1 s at the cap (0.1 m/s, less the 0.1 s ramp's 5 mm) and a little turning after
    assert 0.09 < metrics["path_length_m"] < 0.11
    assert (
        runner.invoke(app, ["metrics", "--pause-ms", "400"], input=drive_out).stdout.count('"pauses": 0') == 1
    )


def test_the_metrics_command_refuses_what_is_not_a_log():
    result = runner.invoke(app, ["metrics"], input='{"t": 0}\nnot json\n')
    assert result.exit_code == 2
    assert "line 2 is not JSON" in result.output
