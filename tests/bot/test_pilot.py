"""`pointandgo pilot`: simulated participants through a server it starts (on SQLite),
then the export and the analysis. The pilot's database holds exactly what each bot did
(every answer it sent, every trial it ran with the outcome it saw and every tick of it);
Table II's completion times are the means, over the participants, of the times their
trials' rows say (the export), each trial row is a trial a bot drove, and the RM-ANOVA
is statsmodels' of those rows."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image
from sqlmodel import Session, select
from statsmodels.stats.anova import AnovaRM

from server.background import running_server
from server.bot.participant import DEAD_ZONE
from server.protocols import runnable
from study.protocol.presets import load_preset_file
from study.storage.database import make_engine
from study.storage.tables import Participant, Response, Trial
from tests.bot.bot_study import QUICK_PILOT, assert_every_tick_stored
from tests.databases import sqlite_url

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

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


def _preset(tmp_path: Path, limit_s: float = TIME_LIMIT_S) -> Path:
    """The quicker pilot, with trials of ``limit_s``."""
    text = QUICK_PILOT.read_text()
    changes = {**CHANGES, "trial_time_limit_s = 60.0": f"trial_time_limit_s = {limit_s}"}
    for old, new in changes.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "pilot.toml"
    path.write_text(text)
    return path


def _pilot(
    preset: Path, out: Path, *options: str, participants: int, environment: dict[str, str] | None = None
) -> tuple[list[str], int]:
    """`pointandgo pilot` of ``participants`` at --speed 3 into ``out``: each finishes.
    Their codes, and the study's id."""
    command = [sys.executable, "-m", "server.cli", "pilot", "--preset", str(preset), "--out", str(out)]
    done = subprocess.run(
        [*command, "--participants", str(participants), "--speed", "3", *options],
        env=environment,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    codes = [f"P{number:02d}" for number in range(1, participants + 1)]
    for code in codes:
        assert f"{code}: finished" in done.stdout
    return codes, int(done.stdout.split(":", 1)[0].removeprefix("study "))


def test_a_pilot_runs_its_bots_and_analyses_what_they_did(tmp_path):
    """Three bots (the analysis's least for its tests): Table II, the RM-ANOVA and the
    completion-time figure are those of the trials the bots drove."""
    out = tmp_path / "pilot"
    codes, _ = _pilot(_preset(tmp_path), out, "--parallel", "3", "--seed", "5", participants=3)
    trials = pd.read_csv(out / "export" / "trials.csv")
    recorded = trials[trials["kind"] == "recorded"]
    lines = [
        json.loads(line)
        for code in codes
        for line in (out / "bots" / f"{code}.jsonl").read_text().splitlines()
    ]
    _check_stored(out / "pilot.db", out / "bots")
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
        assert row["n"] == 3
    assert (out / "results" / "table2.md").read_text().count("|") > 10
    # the one-way RM-ANOVA over the two systems, as statsmodels computes it from the export
    cells = recorded.groupby(["participant", "system"], as_index=False)["completion_time_s"].mean()
    fit = AnovaRM(cells, depvar="completion_time_s", subject="participant", within=["system"]).fit()
    anova = pd.read_csv(out / "results" / "anova.csv").set_index(["metric", "source"])
    row = anova.loc[("completion_time_s", "system")]
    assert (row["ddof1"], row["ddof2"], row["n"]) == (1, 2, 3)
    assert row["F"] == pytest.approx(fit.anova_table.loc["system", "F Value"])
    assert row["p_unc"] == pytest.approx(fit.anova_table.loc["system", "Pr > F"])
    with Image.open(out / "results" / "completion_time.png") as figure:
        assert figure.width > 600
        assert figure.height > 300
        assert np.unique(np.asarray(figure.convert("L"))).size > 2, "something is drawn"


def test_a_pilot_through_a_running_server_makes_its_study_on_that_servers_database(tmp_path):
    """--url: the study on the configured database, the bots through the server at URL;
    refused (nothing run) when that server does not run on the configured database. On
    SQLite, the database holds exactly what the bot did, every step (tests/bot/bot_study.py
    checks the same of the docs' whole quick pilot, a tutorial each, on PostgreSQL). A
    pilot whose bot cannot finish (the rotation ablation's task has no scripted policy)
    exits 1, saying who, after its export and analysis of what was done."""
    preset = _preset(tmp_path, limit_s=8.0)
    served = tmp_path / "served.db"
    command = [sys.executable, "-m", "server.cli", "pilot", "--preset", str(preset), "--participants", "1"]
    with running_server(environment={"POINTANDGO_DATABASE_URL": sqlite_url(served)}) as url:
        elsewhere = {**os.environ, "POINTANDGO_DATABASE_URL": sqlite_url(tmp_path / "other.db")}
        refused = subprocess.run(
            [*command, "--out", str(tmp_path / "refused"), "--url", url],
            env=elsewhere,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert refused.returncode == 2
        assert f"the server at {url} does not know the pilot's participants" in refused.stderr
        assert not any((tmp_path / "refused" / "bots").iterdir())
        out = tmp_path / "pilot"
        here = {**os.environ, "POINTANDGO_DATABASE_URL": sqlite_url(served)}
        _, study_id = _pilot(preset, out, "--url", url, "--seed", "2", participants=1, environment=here)
        ablation = tmp_path / "ablation"
        unfinished = subprocess.run(
            [
                *command[:5],
                "paper-rotation-study",
                *command[6:],
                "--out",
                str(ablation),
                "--url",
                url,
                "--speed",
                "4",
            ],
            env=here,
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert unfinished.returncode == 1, unfinished.stderr[-2000:]
    assert "P01: error: no policy drives the task 'rotation'" in unfinished.stdout
    said = " ".join(unfinished.stderr.split())
    assert "error: 1 of 1 simulated participants did not finish (P01)" in said
    assert f"each bot's lines are in {ablation / 'bots'}" in said
    assert (ablation / "export" / "trials.csv").exists()
    assert (ablation / "results" / "summary.md").exists()
    assert not (out / "pilot.db").exists()
    _check_stored(served, out / "bots", study_id)
    trials = pd.read_csv(out / "export" / "trials.csv")
    assert set(trials["participant"]) == {"P01"}
    assert sorted(trials["system"]) == ["cartesian", "png"], "a recorded trial of each system"
    assert set(trials["kind"]) == {"recorded"}
    assert (trials[trials["kind"] == "recorded"]["completion_time_s"] <= 8.0 + 1e-6).all()


def _given(answers: dict) -> dict:
    """Answers without the questions left out (stored as null)."""
    return {key: value for key, value in answers.items() if value is not None}


def _check_stored(database: Path, bots: Path, study_id: int | None = None) -> None:
    """Each bot's answers and trials, as its lines say, are the database's (of the study
    ``study_id``, or every one), none missing and none more, each ended trial with every
    tick from its start to its end."""
    engine = make_engine(f"sqlite:///{database}")
    with Session(engine) as db:
        pilots = select(Participant)
        if study_id is not None:
            pilots = pilots.where(Participant.study_id == study_id)
        for participant in db.exec(pilots).all():
            lines = [
                json.loads(text) for text in (bots / f"{participant.code}.jsonl").read_text().splitlines()
            ]
            sent = {line["step"]: line["answers"] for line in lines if line.get("answers")}
            stored = db.exec(select(Response).where(Response.participant_id == participant.id)).all()
            assert {r.step_key: _given(r.answers) for r in stored} == {
                key: _given(answers)
                for key, answers in sent.items()
                if key == "about-you" or key.endswith(("-tlx", "-likert"))
            }
            assert participant.status == "finished"
            assert participant.consented_at is not None
            assert participant.finished_at is not None
            assert participant.dead_zone == DEAD_ZONE, "the joystick check kept the dead zone"
            trials = db.exec(select(Trial).where(Trial.participant_id == participant.id)).all()
            ran = {line["trial"]: line["outcome"] for line in lines if "trial" in line}
            assert {trial.id for trial in trials} == set(ran)
            for trial in trials:
                assert ran[trial.id] in ("tried", trial.outcome)
                assert_every_tick_stored(db, trial)
    engine.dispose()


def test_the_quick_pilot_of_the_docs_is_a_runnable_protocol():
    """docs/examples/quick-pilot.toml, which README and docs/bot.md run."""
    preset = runnable(load_preset_file(QUICK_PILOT))
    assert preset.system_names == ("cartesian", "png", "scl")
    assert [task.scene for task in preset.tasks] == ["cabinet"]
