"""`pointandgo drive --control --scene-options`: a study trial's settings drive it again."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from controllers import ControlSettings
from server.cli import app

runner = CliRunner()
FROM_REST = ("drive", "--scene", "banana", "--system", "cartesian", "--no-noise", "--inputs", "-")

FULL_STICK_S = 1.0
"""Simulated seconds of full forward stick: long enough that the cap is held for most of it."""


def _path_length_m(result):
    positions = np.array([json.loads(line)["pinch_pos"] for line in result.stdout.splitlines()])
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum())


@pytest.mark.parametrize("cap_m_s", [0.05, 0.08])
def test_the_linear_speed_cap_given_is_the_one_driven(cap_m_s):
    """Full stick from rest ramps up at the acceleration limit a, then holds the cap v:
    the pinch travels v (T - v / 2a) in T seconds."""
    accel_m_s2 = ControlSettings().linear_accel_m_s2
    control = json.dumps({"linear_speed_m_s": cap_m_s})
    result = runner.invoke(
        app,
        [*FROM_REST, "--duration", str(FULL_STICK_S), "--control", control],
        input=json.dumps({"t": 0.0, "axes": [0, 1, 0]}) + "\n",
    )

    assert result.exit_code == 0, result.output
    expected_m = cap_m_s * (FULL_STICK_S - cap_m_s / (2 * accel_m_s2))
    assert _path_length_m(result) == pytest.approx(expected_m, rel=0.03)


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--control", '{"alpha": 1}', "valid: linear_speed_m_s"),
        ("--control", '{"alpha_rad": "wide"}', "alpha_rad must be a number"),
        ("--control", '{"alpha_rad": -1}', "alpha_rad must be a positive number"),
        ("--control", "[0.785]", "must be a JSON object"),
        ("--scene-options", "{goal", "is not JSON"),
    ],
)
def test_a_bad_setting_is_one_line_and_exit_code_2(option, value, message):
    result = runner.invoke(app, ["drive", "--scene", "banana", "--system", "png", option, value])

    assert result.exit_code == 2
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_scene_options_reach_the_task():
    def run(options):
        arguments = ["drive", "--scene", "translation", "--system", "png", "--duration", "0.05"]
        return runner.invoke(app, [*arguments, "--scene-options", json.dumps(options)])

    assert run({"position": "right"}).exit_code == 0
    refused = run({"position": "nowhere"})
    assert refused.exit_code == 2
    assert "nowhere" in refused.stderr
    assert "right" in refused.stderr
