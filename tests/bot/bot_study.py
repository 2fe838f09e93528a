"""What the bot-study tests share (one module per database, so that the two run on
two workers at once: each takes a minute and a half).

`pointandgo bot` does a shortened study (the cabinet, each of the user study's systems)
against a real `pointandgo serve`, on SQLite and on PostgreSQL; the database then
holds exactly what the bot did: each step's answers, each trial with the outcome the
bot saw and a whole tick log, the ranking it gave."""

import json
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest
import sqlalchemy as sa
from sqlmodel import Session, select

from controllers import SYSTEM_NAMES
from server.background import running_server
from study.participants.enrolment import create_study
from study.protocol.presets import Preset, load_preset_file
from study.storage.database import make_engine
from study.storage.tables import Participant, Ranking, Response, TickBatch, Trial
from tests.lab import LAB_CONTACT

TIME_LIMIT_S = 22.0
"""Each trial's limit: a trial the bot does not finish ends by then. Its Cartesian trial
of the cabinet succeeds in about 16 s (at --speed 3: docs/bot.md)."""
CONTROL_DT_S = 0.01
QUICK_PILOT = Path(__file__).parents[2] / "docs" / "examples" / "quick-pilot.toml"
"""The docs' quick pilot: the cabinet, Cartesian, Point and Go and SCL, a tutorial each,
one recorded trial each, TLX and Likert after each block, the ranking."""


def make_participant(database_url: str, tmp_path) -> tuple[str, str]:
    protocol = load_preset_file(QUICK_PILOT).protocol()
    preset = Preset.from_protocol(
        {**protocol, "settings": {**protocol["settings"], "trial_time_limit_s": TIME_LIMIT_S}}
    )
    engine = make_engine(database_url)
    with Session(engine) as session:
        _, (participant,) = create_study(
            session, preset, 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=11
        )
        token = participant.token
    engine.dispose()
    return database_url, token


def _bot(url: str, token: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "server.cli", "bot", f"{url}/p/{token}", "--json"]
    command += ["--seed", "3", "--speed", "3"]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _current_step(url: str, token: str) -> str:
    with urllib.request.urlopen(f"{url}/api/p/{token}", timeout=30) as answer:
        return json.loads(answer.read())["step"]["key"]


def check_a_whole_study(participant_link: tuple[str, str], tmp_path) -> None:
    """Killed once, after the first tutorial, and started again on the same link, the bot
    goes on from the step the participant is at, as a person reopening it would."""
    database_url, token = participant_link
    log = tmp_path / "server.log"
    with running_server(log=log, environment={"POINTANDGO_DATABASE_URL": database_url}) as url:
        first = _bot(url, token)
        assert first.stdout is not None
        lines = []
        for text in first.stdout:
            lines.append(json.loads(text))
            if lines[-1].get("step") == "b1-tutorial" and "answers" in lines[-1]:
                first.send_signal(signal.SIGKILL)
                break
        first.wait(timeout=30)
        resumed_at = _current_step(url, token)
        second = _bot(url, token)
        out, err = second.communicate(timeout=600)
    assert second.returncode == 0, err[-2000:]
    again = [json.loads(line) for line in out.splitlines()]
    assert again[0]["step"] == resumed_at != "b1-tutorial"
    assert not {line.get("step") for line in again if "answers" in line} & {
        line.get("step") for line in lines if "answers" in line
    }
    lines += again
    assert lines[-1] == {"status": "finished", "code": "P01"}
    assert "Traceback" not in log.read_text()

    engine = make_engine(database_url)
    with Session(engine) as session:
        participant = session.exec(select(Participant).where(Participant.token == token)).one()
        labels = {f"System {chr(65 + i)}": name for i, name in enumerate(participant.system_order)}
        # the systems, as the bot found them out in each tutorial's free practice (and, for
        # the one whose tutorial the killed bot had done, at its trial's start)
        found = {line["system_label"]: line["system"] for line in lines if line.get("outcome") == "tried"}
        assert found == labels
        answered = {line["step"]: line["answers"] for line in lines if "answers" in line}
        about = answered["about-you"]
        for field, value in about.items():
            assert getattr(participant, field) == value
        responses = session.exec(select(Response).where(Response.participant_id == participant.id)).all()
        assert {r.step_key: r.answers for r in responses} == {
            key: answers
            for key, answers in answered.items()
            if key == "about-you" or key.endswith(("-tlx", "-likert"))
        }
        (ranking,) = session.exec(select(Ranking).where(Ranking.participant_id == participant.id)).all()
        assert ranking.systems == [labels[label] for label in answered["ranking"]["order"]]

        trials = {t.id: t for t in session.exec(select(Trial).where(Trial.participant_id == participant.id))}
        driven = [line for line in lines if "trial" in line and line.get("outcome") != "tried"]
        probed = [line for line in lines if line.get("outcome") == "tried" and line["kind"] == "trial"]
        assert [line["system_label"] for line in probed] == ["System A"]
        assert len(driven) == 3
        for line in driven:
            trial = trials[line["trial"]]
            assert trial.kind == "recorded"
            assert trial.outcome == line["outcome"] in ("success", "timeout"), (trial.outcome, line)
            assert trial.mode_switches == line["hud"]["mode_switches"]
            # every tick from the start to the end, none missing
            stored = session.exec(
                select(sa.func.sum(TickBatch.n_ticks)).where(TickBatch.trial_id == trial.id)
            ).one()
            assert stored == trial.ticks == round(trial.completion_time_s / CONTROL_DT_S) + 1
            if trial.outcome == "timeout":
                assert trial.completion_time_s == pytest.approx(TIME_LIMIT_S)
        # it drives: the cabinet is opened with Cartesian, within the limit
        recorded = [trial for trial in trials.values() if trial.kind == "recorded"]
        (cartesian,) = [trial for trial in recorded if trial.system == "cartesian"]
        assert cartesian.outcome == "success"
        assert cartesian.completion_time_s < TIME_LIMIT_S
        # the free practices ended when the bot went on, each once
        practices = [t for t in trials.values() if t.kind == "free"]
        assert sorted(t.outcome for t in practices) == ["abandoned"] * 3
    engine.dispose()
