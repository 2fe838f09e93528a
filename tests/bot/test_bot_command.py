"""`pointandgo bot` on a study with practice trials, and on a link its server does not
know. Each practice trial is a trial like a recorded one: the bot runs it through, and
the database holds it, its outcome as the bot saw it and every tick of it, before the
recorded one. A link the server refuses stops the bot at once with exit code 1 and
the server's reason, and nothing is stored."""

import json

import pytest
import sqlalchemy as sa
from sqlmodel import Session, col, select
from typer.testing import CliRunner

from server.background import running_server
from server.cli import app
from study.storage.database import make_engine
from study.storage.tables import Participant, Trial
from tests.bot.bot_study import assert_every_tick_stored, make_participants, start_bot

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

LIMIT_S = 4.0
"""Each trial's limit: the bot, without the view (its stick tried without aim), times out."""
PRACTICE = 2


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_bot_does_the_practice_trials_then_the_recorded_one_and_stops_on_a_link_refused(
    database_url, tmp_path
):
    (token,) = make_participants(
        database_url, systems=["cartesian"], limit_s=LIMIT_S, scene="banana", practice=PRACTICE
    )
    log = tmp_path / "server.log"
    environment = {"POINTANDGO_DATABASE_URL": database_url, "POINTANDGO_VIEWER": "false"}
    with running_server(log=log, environment=environment) as url:
        bot = start_bot(url, token, view=False, speed=4.0)
        out, err = bot.communicate(timeout=120)
        engine = make_engine(database_url)
        with Session(engine) as db:
            before = db.exec(select(sa.func.count()).select_from(Trial)).one()
        refused = CliRunner().invoke(app, ["bot", "no-such-token", "--url", url, "--json"])
    assert bot.returncode == 0, err[-2000:]
    assert "Traceback" not in log.read_text()
    lines = [json.loads(text) for text in out.splitlines()]
    assert lines[-1]["status"] == "finished"

    driven = [line for line in lines if "trial" in line and line["outcome"] != "tried"]
    with Session(engine) as db:
        participant = db.exec(select(Participant).where(col(Participant.token) == token)).one()
        trials = db.exec(
            select(Trial).where(col(Trial.participant_id) == participant.id, col(Trial.kind) != "free")
        ).all()
        trials = sorted(trials, key=lambda trial: trial.id)
        assert [(t.kind, t.step_key) for t in trials] == [
            *(("practice", f"b1-practice-{i}") for i in range(1, PRACTICE + 1)),
            ("recorded", "b1-trial-1"),
        ]
        assert [line["trial"] for line in driven] == [t.id for t in trials]
        for trial, line in zip(trials, driven, strict=True):
            assert line["step"] == trial.step_key
            assert trial.outcome == line["outcome"] == "timeout"
            assert trial.completion_time_s == pytest.approx(LIMIT_S)
            assert_every_tick_stored(db, trial)
        after = db.exec(select(sa.func.count()).select_from(Trial)).one()
    engine.dispose()

    assert refused.exit_code == 1
    (said,) = [json.loads(text) for text in refused.stdout.splitlines()]
    assert said["error"].startswith("GET /: 404 "), said
    assert refused.stderr.strip() == f"stopped: {said['error']}"
    assert after == before, "nothing stored for the refused link"
