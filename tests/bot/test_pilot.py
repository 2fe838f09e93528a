"""`pointandgo pilot`: simulated participants through a server it starts, then the
export and the analysis. Table II's completion times are the means, over the
participants, of the times their trials' rows say (the export), and each trial row
is a trial a bot drove."""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from server.protocols import runnable
from study.protocol.presets import load_preset_file
from tests.bot.bot_study import QUICK_PILOT

TIME_LIMIT_S = 22.0
CHANGES = {
    "trial_time_limit_s = 60.0": f"trial_time_limit_s = {TIME_LIMIT_S}",
    'tutorial = "first-time"': 'tutorial = "none"',
    'questionnaires_per_block = ["tlx", "likert"]': 'questionnaires_per_block = ["tlx"]',
    'final = "ranking"': 'final = "preference"',
    '[[systems]]\nname = "scl"\nmodes = ["scl"]\n': "",
}
"""The docs' quick pilot made quicker: two systems, no tutorial (the bots find out the
systems at their trials' start), the TLX and the preference."""


def _preset(tmp_path: Path) -> Path:
    text = QUICK_PILOT.read_text()
    for old, new in CHANGES.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "pilot.toml"
    path.write_text(text)
    return path


def test_a_pilot_runs_its_bots_and_analyses_what_they_did(tmp_path):
    preset = _preset(tmp_path)
    out = tmp_path / "pilot"
    command = [sys.executable, "-m", "server.cli", "pilot", "--preset", str(preset), "--out", str(out)]
    done = subprocess.run(
        [*command, "--participants", "2", "--parallel", "2", "--seed", "5", "--speed", "3"],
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
    # the bots drive: with Cartesian, the cabinet opens within the limit (about 16 s at --speed 3)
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
    preset = runnable(load_preset_file(QUICK_PILOT))
    assert preset.system_names == ("cartesian", "png", "scl")
    assert [task.scene for task in preset.tasks] == ["cabinet"]
