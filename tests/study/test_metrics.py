"""A trial's metrics against the reference's definitions, on logs with known answers."""

import json

import pytest
from typer.testing import CliRunner

from server.cli import app
from study.metrics import MetricsError, trial_metrics

DT = 0.01
runner = CliRunner()


def log(*segments, mode="translation", success_at=None):
    """Tick records at 100 Hz from (seconds, axes[, mode]) segments, the pinch moving
    1 mm a tick along x whenever an axis is off neutral; the start record first."""
    records = [{"t": 0.0, "mode": mode, "axes": [0, 0, 0], "pinch_pos": [0.0, 0.0, 0.0], "success": False}]
    x = 0.0
    for seconds, axes, *rest in segments:
        mode = rest[0] if rest else mode
        for _ in range(round(seconds / DT)):
            x += 0.001 if any(axes) else 0.0
            t = round(len(records) * DT, 6)
            done = success_at is not None and t >= success_at - 1e-9
            records.append(
                {"t": t, "mode": mode, "axes": list(axes), "pinch_pos": [x, 0, 0], "success": done}
            )
    return records


PUSH, REST = [0, 1, 0], [0, 0, 0]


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


def test_any_axis_off_neutral_is_input():
    twist, sideways = [0, 0, -0.2], [0.3, 0, 0]
    assert trial_metrics(log((0.3, twist), (0.2, REST), (0.3, sideways))).pauses == 1


def test_mode_switches_and_time_in_each_mode():
    records = log((1.0, PUSH), (0.5, REST, "rotation"), (0.25, PUSH, "translation"), (0.3, REST, "rotation"))
    metrics = trial_metrics(records)
    assert metrics.mode_switches == 3
    assert metrics.time_in_mode_s == pytest.approx({"translation": 1.25, "rotation": 0.8})
    assert sum(metrics.time_in_mode_s.values()) == pytest.approx(metrics.completion_time_s)


def test_path_length_of_the_pinch_up_to_completion():
    # 1 mm a tick while pushing: 1.5 s is 150 mm, and nothing after the success counts
    assert trial_metrics(log((1.5, PUSH), (1.0, REST))).path_length_m == pytest.approx(0.150)
    assert trial_metrics(log((1.5, PUSH), success_at=1.0)).path_length_m == pytest.approx(0.100)


def test_a_bad_log_is_refused_with_the_record_named():
    with pytest.raises(MetricsError, match="no records"):
        trial_metrics([])
    records = log((0.2, PUSH))
    del records[3]["axes"]
    with pytest.raises(MetricsError, match="record 4 has no axes"):
        trial_metrics(records)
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
