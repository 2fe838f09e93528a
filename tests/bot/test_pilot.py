"""`pointandgo pilot`: simulated participants through a server it starts, then the
export and the analysis. Table II's completion times are the means, over the
participants, of the times their trials' rows say (the export), and each trial row
is a trial a bot drove."""

import json
import subprocess
import sys

import pandas as pd
import pytest

TIME_LIMIT_S = 25.0
PRESET = f"""
version = "pilot-1"
title = "Pilot test study"
description = "One task, two systems, one recorded trial each, no tutorial."
notes = ""
task_order = "paper"
tutorial = "none"
practice_trials = 0
recorded_trials = 1
questionnaires_per_block = ["tlx"]
final = "preference"

[settings]
alpha_deg = 45.0
linear_speed_m_s = 0.10
angular_speed_rad_s = 0.6
trial_time_limit_s = {TIME_LIMIT_S}
pause_threshold_s = 0.1
start_noise = true

[[systems]]
name = "cartesian"
modes = ["translation", "rotation"]

[[systems]]
name = "png"
modes = ["translation", "rotation"]

[[tasks]]
scene = "cabinet"
"""


def test_a_pilot_runs_its_bots_and_analyses_what_they_did(tmp_path):
    preset = tmp_path / "pilot.toml"
    preset.write_text(PRESET)
    out = tmp_path / "pilot"
    command = [sys.executable, "-m", "server.cli", "pilot", "--preset", str(preset), "--out", str(out)]
    done = subprocess.run(
        [*command, "--participants", "2", "--parallel", "2", "--seed", "5", "--speed", "2"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "P01: finished" in done.stdout
    assert "P02: finished" in done.stdout
    trials = pd.read_csv(out / "export" / "trials.csv")
    recorded = trials[trials["kind"] == "recorded"]
    lines = [
        json.loads(line)
        for code in ("P01", "P02")
        for line in (out / "bots" / f"{code}.jsonl").read_text().splitlines()
    ]
    # each trial the bots drove (a probe of a system not yet known is "tried", in the same trial)
    driven = {line["trial"]: line["outcome"] for line in lines if line.get("outcome") not in (None, "tried")}
    assert dict(zip(recorded["trial_id"], recorded["outcome"], strict=True)) == driven
    assert (recorded["completion_time_s"] <= TIME_LIMIT_S + 1e-6).all()
    # the bots drive: with Cartesian, the cabinet opens within the limit (about 18 s)
    assert (recorded[recorded["system"] == "cartesian"]["outcome"] == "success").all()
    table = pd.read_csv(out / "results" / "table2.csv")
    times = table[(table["metric"] == "completion_time_s") & (table["task"] == "cabinet")]
    for system, row in times.set_index("system").iterrows():
        own = recorded[recorded["system"] == system].groupby("participant")["completion_time_s"].mean()
        assert row["mean"] == pytest.approx(own.mean())
        assert row["n"] == 2
    assert (out / "results" / "table2.md").read_text().count("|") > 10


def test_the_quick_pilot_of_the_docs_is_a_runnable_protocol():
    """docs/examples/quick-pilot.toml, which README and docs/bot.md run."""
    from pathlib import Path

    from server.protocols import runnable
    from study.protocol.presets import load_preset_file

    preset = runnable(load_preset_file(Path(__file__).parents[2] / "docs" / "examples" / "quick-pilot.toml"))
    assert preset.system_names == ("cartesian", "png", "scl")
    assert [task.scene for task in preset.tasks] == ["cabinet"]
