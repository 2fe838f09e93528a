"""The study database on SQLite and PostgreSQL: the engine's settings, what the schema
refuses, and every table's values read back as written."""

import threading
import time
from datetime import UTC, datetime, timedelta, timezone

import pytest
import sqlalchemy as sa
from sqlmodel import Session, select
from typer.testing import CliRunner

from server.cli import app
from study.storage import database
from study.storage.tables import (
    EVENT_KINDS,
    INSTRUMENTS,
    PARTICIPANT_STATUSES,
    RANKING_KINDS,
    TRIAL_KINDS,
    TRIAL_OUTCOMES,
    Participant,
    Ranking,
    Response,
    Study,
    TickBatch,
    Trial,
    TrialEvent,
    utc_now,
)
from tests.databases import sqlite_url

runner = CliRunner()

UNREACHABLE_POSTGRESQL = "postgresql://postgres@127.0.0.1:1/nothing"
"""Port 1 (tcpmux) has no PostgreSQL behind it: the connection is refused at once."""

# Factories: the smallest valid row of each table; a test overrides what it is about.


def _study(**values):
    return Study(
        **{
            "name": "pilot",
            "preset": "paper-user-study",
            "preset_version": "1",
            "protocol": {"name": "paper-user-study"},
            "settings": {"alpha_deg": 45.0},
            "seed": 7,
            **values,
        }
    )


def _participant(study_id, **values):
    return Participant(
        **{
            "study_id": study_id,
            "preset_version": "1",
            "code": "P01",
            "token": "token-P01",
            "slot": 0,
            "system_order": ["png", "cartesian"],
            "task_order": ["banana"],
            **values,
        }
    )


def _trial(participant, **values):
    return Trial(
        **{
            "participant_id": participant.id,
            "preset_version": "1",
            "step_key": "b1-trial-1",
            "block": 1,
            "system": "png",
            "task": "banana",
            "kind": "recorded",
            "index": 1,
            "seed": 11,
            "modes": ["translation", "rotation"],
            "settings": {"linear_speed_m_s": 0.1},
            **values,
        }
    )


def _stored(session, row):
    session.add(row)
    session.commit()
    session.refresh(row)
    return row


@pytest.fixture
def participant(engine):
    with Session(engine, expire_on_commit=False) as session:
        study = _stored(session, _study())
        return _stored(session, _participant(study.id))


def _refused(engine, row):
    """Whether the database refuses to store the row (an integrity error), storing nothing."""
    table = type(row)
    with Session(engine, expire_on_commit=False) as session:
        before = len(session.exec(select(table)).all())
        session.add(row)
        with pytest.raises(sa.exc.IntegrityError):
            session.commit()
        session.rollback()
        return len(session.exec(select(table)).all()) == before


# The engine.


def test_sqlite_runs_in_wal_mode_with_foreign_keys_and_a_busy_timeout(tmp_path):
    engine = database.make_engine(sqlite_url(tmp_path / "new" / "folder" / "study.db"))
    try:
        with engine.connect() as connection:
            pragma = lambda name: connection.exec_driver_sql(f"PRAGMA {name}").scalar()  # noqa: E731
            assert pragma("journal_mode") == "wal"
            assert pragma("foreign_keys") == 1
            assert pragma("busy_timeout") == database.SQLITE_BUSY_TIMEOUT_MS
    finally:
        engine.dispose()
    assert (tmp_path / "new" / "folder" / "study.db").is_file()


def test_writers_in_two_threads_wait_their_turn(engine):
    """The recorder thread and a request may write at once: the second waits for the
    first's commit (SQLite's busy timeout, PostgreSQL's row locks) instead of failing."""
    first_holds_its_transaction = threading.Event()
    failures = []

    def second_writer():
        first_holds_its_transaction.wait()
        try:
            with Session(engine) as session:
                session.add(_study(name="second"))
                session.commit()
        except sa.exc.OperationalError as error:
            failures.append(error)

    thread = threading.Thread(target=second_writer)
    thread.start()
    with Session(engine) as session:
        session.add(_study(name="first"))
        session.flush()
        first_holds_its_transaction.set()
        time.sleep(0.2)  # the second writer reaches the lock meanwhile
        session.commit()
    thread.join()

    assert failures == []
    with Session(engine) as session:
        assert sorted(study.name for study in session.exec(select(Study))) == ["first", "second"]


@pytest.mark.parametrize(
    "url",
    [
        "postgresql://postgres@127.0.0.1:5432/study",
        "postgres://postgres@127.0.0.1:5432/study",
        "postgresql+psycopg://postgres@127.0.0.1:5432/study",
    ],
)
def test_postgresql_goes_through_psycopg_3(url):
    engine = database.make_engine(url)
    assert (engine.dialect.name, engine.dialect.driver) == ("postgresql", "psycopg")
    assert engine.url.database == "study"


@pytest.mark.parametrize(
    ("url", "problem"),
    [
        ("not a url", "not a database URL"),
        ("mysql://root@localhost/study", "unsupported database 'mysql'"),
        ("postgresql+psycopg2://postgres@localhost/study", "unsupported database"),
        ("sqlite://", "in-memory"),
        ("sqlite:///:memory:", "in-memory"),
    ],
)
def test_a_url_that_is_neither_a_sqlite_file_nor_postgresql_is_refused(url, problem):
    with pytest.raises(database.DatabaseError, match=problem) as refused:
        database.make_engine(url)
    assert "sqlite:///" in str(refused.value)


def test_an_unreachable_server_is_a_database_error_in_one_line():
    with pytest.raises(database.DatabaseError, match="cannot open the database") as refused:
        database.upgrade(UNREACHABLE_POSTGRESQL)
    assert "\n" not in str(refused.value)


def test_a_password_never_shows_in_an_error():
    with pytest.raises(database.DatabaseError) as refused:
        database.upgrade("postgresql://postgres:hunter2@127.0.0.1:1/nothing")
    assert "hunter2" not in str(refused.value)


# What the schema refuses.


def test_a_participant_status_outside_the_valid_ones_is_refused(engine, participant):
    assert "gone" not in PARTICIPANT_STATUSES
    assert _refused(
        engine,
        _participant(participant.study_id, code="P02", token="t2", status="gone"),
    )


def test_trial_outcomes_and_kinds_outside_the_valid_ones_are_refused(engine, participant):
    assert "lost" not in TRIAL_OUTCOMES
    assert "warmup" not in TRIAL_KINDS
    assert _refused(engine, _trial(participant, outcome="lost", ended_at=utc_now()))
    assert _refused(engine, _trial(participant, kind="warmup"))


def test_a_trial_is_ended_exactly_when_it_is_not_running(engine, participant):
    assert _refused(engine, _trial(participant, outcome="running", ended_at=utc_now()))
    assert _refused(engine, _trial(participant, outcome="success", ended_at=None))


def test_a_participant_has_at_most_one_running_trial(engine, participant):
    with Session(engine, expire_on_commit=False) as session:
        _stored(session, _trial(participant, step_key="b1-practice-1"))
    assert _refused(engine, _trial(participant, step_key="b1-trial-1"))
    with Session(engine, expire_on_commit=False) as session:
        _stored(
            session, _trial(participant, step_key="b1-trial-1", outcome="interrupted", ended_at=utc_now())
        )


def test_one_attempt_number_per_step(engine, participant):
    with Session(engine, expire_on_commit=False) as session:
        _stored(session, _trial(participant, outcome="interrupted", ended_at=utc_now()))
    assert _refused(engine, _trial(participant, outcome="success", ended_at=utc_now()))
    with Session(engine, expire_on_commit=False) as session:
        assert _stored(session, _trial(participant, attempt=2)).attempt == 2


@pytest.mark.parametrize(("index", "attempt", "seed"), [(0, 1, 1), (1, 0, 1), (1, 1, -1)])
def test_trial_numbers_start_at_one_and_seeds_are_not_negative(engine, participant, index, attempt, seed):
    assert _refused(engine, _trial(participant, index=index, attempt=attempt, seed=seed))


def test_event_kinds_instruments_and_ranking_kinds_outside_the_valid_ones_are_refused(engine, participant):
    with Session(engine, expire_on_commit=False) as session:
        trial = _stored(session, _trial(participant))
    assert "teleport" not in EVENT_KINDS
    assert "sus" not in INSTRUMENTS
    assert "vote" not in RANKING_KINDS
    assert _refused(engine, TrialEvent(trial_id=trial.id, preset_version="1", tick=0, t=0.0, kind="teleport"))
    assert _refused(
        engine,
        Response(
            participant_id=participant.id, preset_version="1", step_key="b1-sus", instrument="sus", answers={}
        ),
    )
    assert _refused(
        engine,
        Ranking(
            participant_id=participant.id,
            preset_version="1",
            step_key="ranking",
            kind="vote",
            systems=["png"],
        ),
    )


def test_a_token_is_unique_across_studies_and_a_code_within_a_study(engine, participant):
    with Session(engine, expire_on_commit=False) as session:
        other = _stored(session, _study(name="second"))
    assert _refused(engine, _participant(other.id, code="P07", token=participant.token))
    assert _refused(engine, _participant(participant.study_id, token="fresh"))
    with Session(engine, expire_on_commit=False) as session:
        assert _stored(session, _participant(other.id, token="fresh")).code == participant.code


def test_a_double_submit_of_a_step_stores_one_response_and_one_ranking(engine, participant):
    def response():
        return Response(
            participant_id=participant.id, preset_version="1", step_key="b1-tlx", instrument="tlx", answers={}
        )

    def ranking():
        return Ranking(
            participant_id=participant.id, preset_version="1", step_key="ranking", kind="ranking", systems=[]
        )

    with Session(engine, expire_on_commit=False) as session:
        _stored(session, response())
        _stored(session, ranking())
    assert _refused(engine, response())
    assert _refused(engine, ranking())


def test_a_row_pointing_at_a_missing_parent_is_refused(engine):
    assert _refused(engine, _participant(12345))


@pytest.mark.parametrize(
    "values",
    [{"dead_zone": -0.1}, {"dead_zone": 1.0}, {"speed_scale": 0.0}, {"slot": -1}, {"step": -1}],
)
def test_participant_settings_outside_their_ranges_are_refused(engine, participant, values):
    assert _refused(engine, _participant(participant.study_id, code="P02", token="t2", **values))


def test_a_tick_batch_is_unique_in_its_trial_and_its_times_are_in_order(engine, participant):
    with Session(engine, expire_on_commit=False) as session:
        trial = _stored(session, _trial(participant))

    def batch(**values):
        return TickBatch(
            **{"trial_id": trial.id, "preset_version": "1", "seq": 0, "first_tick": 0, "n_ticks": 25}
            | {"t_first": 0.0, "t_last": 0.24, "data": b"x", **values}
        )

    with Session(engine, expire_on_commit=False) as session:
        _stored(session, batch())
    assert _refused(engine, batch())
    assert _refused(engine, batch(seq=1, t_first=0.5, t_last=0.25))


def test_a_naive_time_is_refused_and_nothing_is_stored(engine):
    with Session(engine, expire_on_commit=False) as session:
        session.add(_study(created_at=datetime(2026, 12, 16, 9, 0)))
        with pytest.raises(sa.exc.StatementError, match="timezone-aware"):
            session.commit()
        session.rollback()
        assert session.exec(select(Study)).all() == []


# Round trips: what is read back (in a new session, from the database) is what was written.

CEST = timezone(timedelta(hours=2))
NESTED = {"alpha_deg": 45.0, "modes": ["translation", "rotation"], "nested": {"é": [1, 2.5, None, True]}}
EVERY_BYTE = bytes(range(256)) * 4 + b"\x00" * 16


def _read_back(engine, table, row_id):
    with Session(engine, expire_on_commit=False) as session:
        return session.get(table, row_id)


def test_times_read_back_as_the_same_instant_in_aware_utc(engine):
    written = datetime(2026, 12, 16, 9, 30, 15, 123456, tzinfo=CEST)
    with Session(engine, expire_on_commit=False) as session:
        study = _stored(session, _study(created_at=written, closed_at=None))
    read = _read_back(engine, Study, study.id)
    assert read.created_at == written
    assert read.created_at.tzinfo == UTC
    assert read.created_at.hour == 7
    assert read.closed_at is None


def test_a_study_round_trips(engine):
    with Session(engine, expire_on_commit=False) as session:
        study = _stored(session, _study(protocol=NESTED, settings={"pause_threshold_s": 0.1}, seed=2**63 - 1))
    read = _read_back(engine, Study, study.id)
    assert (read.protocol, read.settings, read.seed, read.next_slot) == (
        NESTED,
        {"pause_threshold_s": 0.1},
        2**63 - 1,
        0,
    )
    assert read.created_at.tzinfo == UTC
    assert abs(read.created_at - utc_now()) < timedelta(minutes=1)


def test_a_participant_round_trips(engine, participant):
    consented = datetime(2026, 12, 16, 8, 0, tzinfo=UTC)
    with Session(engine, expire_on_commit=False) as session:
        row = session.get(Participant, participant.id)
        row.mapping = NESTED
        row.age, row.gender, row.handedness = 34, "woman", "left"
        row.robot_experience, row.joystick_experience = "none", "daily"
        row.consented_at, row.status, row.step = consented, "active", 3
        _stored(session, row)
    read = _read_back(engine, Participant, participant.id)
    assert (read.system_order, read.task_order, read.mapping) == (["png", "cartesian"], ["banana"], NESTED)
    assert (read.dead_zone, read.speed_scale) == (0.1, 1.0)
    assert (read.age, read.gender, read.handedness, read.robot_experience, read.joystick_experience) == (
        34,
        "woman",
        "left",
        "none",
        "daily",
    )
    assert (read.consented_at, read.status, read.step) == (consented, "active", 3)
    assert read.consented_at.tzinfo == UTC


def test_a_trial_round_trips_with_its_metrics(engine, participant):
    started = datetime(2026, 12, 16, 8, 0, tzinfo=UTC)
    ended = started + timedelta(seconds=42.5)
    metrics = {
        "completion_time_s": 42.53,
        "mode_switches": 4,
        "pauses": 2,
        "path_length_m": 1.0 / 3.0,
        "time_in_mode_s": {"translation": 30.25, "rotation": 12.28},
        "pause_threshold_s": 0.1,
        "ticks": 4253,
    }
    with Session(engine, expire_on_commit=False) as session:
        trial = _stored(
            session,
            _trial(
                participant,
                scene_options={"goal": [0.5, -0.25, 0.9]},
                started_at=started,
                ended_at=ended,
                outcome="success",
                seed=2**40 + 3,
                **metrics,
            ),
        )
    read = _read_back(engine, Trial, trial.id)
    assert {key: getattr(read, key) for key in metrics} == metrics
    assert (read.started_at, read.ended_at, read.outcome, read.seed) == (started, ended, "success", 2**40 + 3)
    assert (read.scene_options, read.modes) == ({"goal": [0.5, -0.25, 0.9]}, ["translation", "rotation"])
    assert (read.attempt, read.outcome_reason) == (1, None)


def test_a_tick_batch_round_trips_every_byte(engine, participant):
    with Session(engine, expire_on_commit=False) as session:
        trial = _stored(session, _trial(participant))
        batch = _stored(
            session,
            TickBatch(
                trial_id=trial.id,
                preset_version="1",
                seq=3,
                first_tick=75,
                n_ticks=25,
                t_first=0.75,
                t_last=0.99,
                data=EVERY_BYTE,
            ),
        )
    read = _read_back(engine, TickBatch, batch.id)
    assert read.data == EVERY_BYTE
    assert (read.seq, read.first_tick, read.n_ticks, read.t_first, read.t_last) == (3, 75, 25, 0.75, 0.99)


def test_an_event_a_response_and_a_ranking_round_trip(engine, participant):
    submitted = datetime(2026, 12, 16, 8, 5, tzinfo=CEST)
    with Session(engine, expire_on_commit=False) as session:
        trial = _stored(session, _trial(participant))
        event = _stored(
            session,
            TrialEvent(
                trial_id=trial.id, preset_version="1", tick=120, t=1.2, kind="mode_switch", detail=NESTED
            ),
        )
        response = _stored(
            session,
            Response(
                participant_id=participant.id,
                preset_version="1",
                step_key="about-you",
                instrument="demographics",
                answers={"age": 34, "gender": None},
                submitted_at=submitted,
            ),
        )
        ranking = _stored(
            session,
            Ranking(
                participant_id=participant.id,
                preset_version="1",
                step_key="ranking",
                kind="ranking",
                systems=["cartesian", "png", "png-vel"],
            ),
        )
    read_event = _read_back(engine, TrialEvent, event.id)
    assert (read_event.tick, read_event.t, read_event.kind, read_event.detail) == (
        120,
        1.2,
        "mode_switch",
        NESTED,
    )
    read_response = _read_back(engine, Response, response.id)
    assert (read_response.system, read_response.block, read_response.task) == (None, None, None)
    assert (read_response.answers, read_response.submitted_at) == ({"age": 34, "gender": None}, submitted)
    assert read_response.submitted_at.tzinfo == UTC
    read_ranking = _read_back(engine, Ranking, ranking.id)
    assert read_ranking.systems == ["cartesian", "png", "png-vel"]


# The command line.


def test_db_upgrade_creates_a_fresh_sqlite_database_at_head(tmp_path):
    path = tmp_path / "lab" / "study.db"

    result = runner.invoke(app, ["db", "upgrade", "--url", sqlite_url(path)])

    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == f"{database.head_revision()} (head)"
    assert database.current_revision(sqlite_url(path)) == database.head_revision()


def test_db_upgrade_uses_the_configured_database(tmp_path, monkeypatch):
    url = sqlite_url(tmp_path / "configured.db")
    monkeypatch.setenv("POINTANDGO_DATABASE_URL", url)

    assert runner.invoke(app, ["db", "upgrade"]).exit_code == 0
    assert database.current_revision(url) == database.head_revision()


def test_db_current_says_where_a_database_is(database_url, tmp_path):
    at_head = runner.invoke(app, ["db", "current", "--url", database_url])
    missing = runner.invoke(app, ["db", "current", "--url", sqlite_url(tmp_path / "none.db")])

    assert at_head.stdout.strip() == f"{database.head_revision()} (head)"
    assert missing.stdout.startswith("none")
    assert not (tmp_path / "none.db").exists()


@pytest.mark.parametrize("url", ["nonsense", "mysql://root@localhost/study", UNREACHABLE_POSTGRESQL])
def test_db_upgrade_with_a_bad_url_or_an_unreachable_server_says_so_in_one_line(url):
    result = runner.invoke(app, ["db", "upgrade", "--url", url])

    assert result.exit_code == 2
    assert result.stderr.startswith("error: ")
    assert len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_serve_migrates_the_database_before_the_server_starts(tmp_path, monkeypatch):
    url = sqlite_url(tmp_path / "served.db")
    monkeypatch.setenv("POINTANDGO_DATABASE_URL", url)
    monkeypatch.setenv("POINTANDGO_VIEWER", "false")
    revisions_at_start = []
    monkeypatch.setattr(
        "uvicorn.run", lambda *_, **__: revisions_at_start.append(database.current_revision(url))
    )

    result = runner.invoke(app, ["serve"])

    assert result.exit_code == 0, result.output
    assert revisions_at_start == [database.head_revision()]


def test_serve_with_a_bad_database_url_stops_before_the_server_starts(monkeypatch):
    monkeypatch.setenv("POINTANDGO_DATABASE_URL", "nonsense")
    started = []
    monkeypatch.setattr("uvicorn.run", lambda *_, **__: started.append(True))

    result = runner.invoke(app, ["serve"])

    assert result.exit_code == 2
    assert result.stderr.startswith("error: not a database URL")
    assert started == []
