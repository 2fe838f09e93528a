"""Issue 19, faults: the database goes away for 5 s during trials (PostgreSQL refuses new
connections to it and the app's are cut, then it lets them in again). The trials keep
running, the recorder catches up, a trial that ends meanwhile has its end stored once the
database is back, and nothing is lost; the participant sees at most a short notice (a
503 that says to try again, which the bot does)."""

import contextlib
import json
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta

import pytest
import sqlalchemy as sa
from sqlmodel import Session, col, select

from server.background import running_server
from server.webapp.error_pages import DATABASE_AWAY
from study.storage.database import make_engine
from study.storage.tables import Participant, TickBatch, Trial
from tests.bot.bot_study import CONTROL_DT_S, in_recorded_trial, make_participants, start_bot
from tests.databases import POSTGRESQL_SERVER
from tests.waiting import until

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

AWAY_S = 5.0
INTO_TRIAL_S = 2.0
ENDS_WHILE_AWAY_S = 5.0
"""The first participant's trials' limit: the recorded one ends while the database is away."""
ENDS_AFTER_S = 14.0
"""The second's: the outage falls in the middle of it."""


@contextlib.contextmanager
def database_away(name: str) -> Iterator[None]:
    """Nobody can connect to the database ``name``, and every connection to it is cut,
    while the block runs."""
    server = sa.create_engine(POSTGRESQL_SERVER, isolation_level="AUTOCOMMIT", poolclass=sa.pool.NullPool)
    with server.connect() as connection:
        connection.exec_driver_sql(f'ALTER DATABASE "{name}" WITH ALLOW_CONNECTIONS false')
        connection.execute(
            sa.text("SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = :name"),
            {"name": name},
        )
    try:
        yield
    finally:
        with server.connect() as connection:
            connection.exec_driver_sql(f'ALTER DATABASE "{name}" WITH ALLOW_CONNECTIONS true')
        server.dispose()


def _answer(url: str) -> tuple[int, str]:
    try:
        with urllib.request.urlopen(url, timeout=30) as answer:
            return answer.status, answer.read().decode()
    except urllib.error.HTTPError as error:
        return error.code, error.read().decode()


def _utc(moment: datetime) -> datetime:
    """A stored moment as UTC (SQLite's come without a zone, and are UTC)."""
    return moment.astimezone(UTC) if moment.tzinfo else moment.replace(tzinfo=UTC)


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
def test_trials_ride_out_five_seconds_without_the_database(database_url, tmp_path):
    (ends_while_away,) = make_participants(database_url, systems=["cartesian"], limit_s=ENDS_WHILE_AWAY_S)
    (ends_after,) = make_participants(database_url, systems=["cartesian"], limit_s=ENDS_AFTER_S)
    tokens = [ends_while_away, ends_after]
    log = tmp_path / "server.log"
    with running_server(log=log, environment={"POINTANDGO_DATABASE_URL": database_url}) as url:
        bots = [start_bot(url, token, view=False, speed=1.0) for token in tokens]
        until(lambda: all(in_recorded_trial(url, token) for token in tokens), timeout_s=60.0)
        time.sleep(INTO_TRIAL_S)
        with database_away(sa.make_url(database_url).database or ""):
            away_from = datetime.now(UTC)
            notices = [_answer(f"{url}/api/p/{ends_after}"), _answer(f"{url}/p/{ends_after}")]
            time.sleep(AWAY_S - (datetime.now(UTC) - away_from).total_seconds())
        away_until = datetime.now(UTC)
        results = [bot.communicate(timeout=120) for bot in bots]
    for bot, (_, err) in zip(bots, results, strict=True):
        assert bot.returncode == 0, err[-2000:]
    lines = [[json.loads(text) for text in out.splitlines()] for out, _ in results]
    assert [bot_lines[-1]["status"] for bot_lines in lines] == ["finished", "finished"]
    server_log = log.read_text()
    assert "not written yet" in server_log, "the outage met the recorder"
    # what a participant's page got meanwhile: a short notice, in words, to try again
    (api_code, api_body), (page_code, page) = notices
    assert (api_code, json.loads(api_body)) == (503, {"detail": DATABASE_AWAY})
    assert page_code == 503
    assert "Please try again in a moment." in page
    assert "Traceback" not in server_log

    engine = make_engine(database_url)
    with Session(engine) as db:
        for token, bot_lines in zip(tokens, lines, strict=True):
            participant = db.exec(select(Participant).where(col(Participant.token) == token)).one()
            assert participant.status == "finished"
            trials = db.exec(select(Trial).where(col(Trial.participant_id) == participant.id)).all()
            seen = {line["trial"]: line["outcome"] for line in bot_lines if "trial" in line}
            assert {trial.id for trial in trials} == set(seen)
            for trial in trials:
                if trial.kind != "recorded":
                    continue
                if token == ends_while_away:  # its clock ran out while the database was away
                    ended = _utc(trial.started_at) + timedelta(seconds=trial.completion_time_s)
                    assert away_from < ended < away_until, (away_from, ended, away_until)
                assert trial.outcome == seen[trial.id] in ("timeout", "success")
                stored = db.exec(
                    select(sa.func.sum(TickBatch.n_ticks)).where(col(TickBatch.trial_id) == trial.id)
                ).one()
                assert stored == trial.ticks == round(trial.completion_time_s / CONTROL_DT_S) + 1
                assert trial.mode_switches is not None, "its metrics were computed from the whole log"
    engine.dispose()
