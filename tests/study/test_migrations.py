"""The migrations: an empty database to head on SQLite and PostgreSQL, the schema they
make is the one study/storage/tables.py declares, and back down to an empty database."""

import ast
import fnmatch
import json
import shutil
import threading
import tomllib

import pytest
import sqlalchemy as sa
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlmodel import Session, SQLModel, col, select
from typer.testing import CliRunner

from server.cli import app
from server.replay import resimulate
from study.storage import database
from study.storage.tables import CONTACT_MAX, Participant, Study, Trial

runner = CliRunner()

TABLES = {
    "study",
    "participant",
    "trial",
    "tick_batch",
    "trial_event",
    "response",
    "ranking",
    "experimenter",
    "admin_session",
    "audit_entry",
    "participant_note",
    "instance",
    "trial_end_request",
}
NEW_IN_0002 = {"experimenter", "admin_session", "audit_entry", "participant_note"}
NEW_IN_0010 = {"instance", "trial_end_request"}


def _table_names(url):
    engine = database.make_engine(url)
    try:
        return set(sa.inspect(engine).get_table_names()) - {"alembic_version"}
    finally:
        engine.dispose()


def _study():
    return Study(name="pilot", preset="p", preset_version="1", protocol={}, settings={}, seed=1)


def test_the_metadata_declares_the_study_tables():
    assert set(SQLModel.metadata.tables) == TABLES


def test_an_empty_database_migrates_to_head(empty_database_url):
    assert database.current_revision(empty_database_url) is None

    reached = database.upgrade(empty_database_url)

    assert reached == database.head_revision()
    assert database.current_revision(empty_database_url) == reached
    assert _table_names(empty_database_url) == TABLES


def test_instances_that_start_together_migrate_once(empty_database_url):
    """Several app instances upgrade the same empty database at once (docker compose up
    --scale app=N): one migrates, the others wait for it and find the schema at head."""
    errors: list[BaseException] = []

    def upgrade() -> None:
        try:
            database.upgrade(empty_database_url)
        except BaseException as error:
            errors.append(error)

    starting = [threading.Thread(target=upgrade) for _ in range(3)]
    for thread in starting:
        thread.start()
    for thread in starting:
        thread.join(timeout=120)
    assert errors == []
    assert database.current_revision(empty_database_url) == database.head_revision()
    assert _table_names(empty_database_url) == TABLES


def test_the_migrated_schema_is_the_one_the_tables_declare(empty_database_url):
    database.upgrade(empty_database_url)
    engine = database.make_engine(empty_database_url)
    try:
        with engine.connect() as connection:
            context = MigrationContext.configure(connection, opts={"compare_type": True})
            assert compare_metadata(context, SQLModel.metadata) == []
            inspector = sa.inspect(connection)
            for name, table in SQLModel.metadata.tables.items():
                declared = {c.name for c in table.constraints if isinstance(c, sa.CheckConstraint)}
                assert {c["name"] for c in inspector.get_check_constraints(name)} == declared, name
    finally:
        engine.dispose()


def test_upgrading_a_database_at_head_changes_nothing(database_url):
    engine = database.make_engine(database_url)
    with Session(engine) as session:
        session.add(_study())
        session.commit()

    assert database.upgrade(database_url) == database.head_revision()

    with Session(engine) as session:
        assert [study.name for study in session.exec(select(Study))] == ["pilot"]
    engine.dispose()


def test_downgrade_to_base_drops_every_table_and_upgrade_rebuilds_them(database_url):
    assert database.downgrade(database_url, "base") is None
    assert _table_names(database_url) == set()

    assert database.upgrade(database_url) == database.head_revision()
    assert _table_names(database_url) == TABLES


def _check_constraints(url, table):
    engine = database.make_engine(url)
    try:
        return {c["name"]: c["sqltext"] for c in sa.inspect(engine).get_check_constraints(table)}
    finally:
        engine.dispose()


def _insert_study_and_participant(connection, status):
    """Study 1 and its participant P01 (with ``status``) as raw rows, in the columns every
    revision since 0001 has."""
    connection.execute(
        sa.text(
            "INSERT INTO study (name, preset, preset_version, protocol, settings, seed, next_slot,"
            " created_at) VALUES ('old', 'p', '1', '{}', '{}', 1, 1, '2026-01-01T00:00:00+00:00')"
        )
    )
    connection.execute(
        sa.text(
            "INSERT INTO participant (study_id, preset_version, code, token, slot, system_order,"
            " task_order, dead_zone, speed_scale, step, status, created_at) VALUES (1, '1', 'P01', 't',"
            " 0, '[]', '[]', 0.1, 1.0, 0, :status, '2026-01-01T00:00:00+00:00')"
        ),
        {"status": status},
    )


def test_0002_keeps_the_rows_there_and_gives_them_the_new_columns_defaults(empty_database_url):
    """Rows made under 0001 get redo_steps [] and demo false; a downgrade to 0001 gives back
    the participant table with every constraint it had."""
    database.upgrade(empty_database_url, "0001")
    checks_0001 = _check_constraints(empty_database_url, "participant")
    engine = database.make_engine(empty_database_url)
    with engine.begin() as connection:
        _insert_study_and_participant(connection, "enrolled")
    engine.dispose()

    database.upgrade(empty_database_url)

    engine = database.make_engine(empty_database_url)
    with Session(engine) as session:
        assert session.exec(select(Study.demo)).one() is False
        assert session.exec(select(Participant.redo_steps, Participant.data_deleted_at)).one() == ([], None)
    engine.dispose()
    assert database.downgrade(empty_database_url, "0001") == "0001"
    assert _check_constraints(empty_database_url, "participant").keys() == checks_0001.keys()
    assert _table_names(empty_database_url) == TABLES - NEW_IN_0002 - NEW_IN_0010


def _insert_trials(url, options_by_task):
    """A study, a participant and one ended png trial per (task, scene options), as raw rows."""
    engine = database.make_engine(url)
    with engine.begin() as connection:
        _insert_study_and_participant(connection, "enrolled")
        for number, (task, options) in enumerate(options_by_task, start=1):
            connection.execute(
                sa.text(
                    "INSERT INTO trial (participant_id, preset_version, step_key, block, system, task, kind,"
                    ' "index", attempt, seed, scene_options, modes, settings, started_at, ended_at, outcome)'
                    " VALUES (1, '1', :key, 1, 'png', :task, 'recorded', 1, 1, 7, :options,"
                    ' \'["translation", "rotation"]\', \'{"start_noise": true}\','
                    " '2026-01-01T00:00:00+00:00', '2026-01-01T00:01:00+00:00', 'success')"
                ),
                {"key": f"b1-trial-{number}", "task": task, "options": json.dumps(options)},
            )
    engine.dispose()


def _scene_options(url):
    """Each trial's scene options, read in SQL (the Trial model is the head's: an older
    revision lacks its later columns)."""
    engine = database.make_engine(url)
    with engine.connect() as connection:
        rows = connection.execute(sa.text("SELECT scene_options FROM trial ORDER BY id")).scalars().all()
    engine.dispose()
    return [json.loads(row) if isinstance(row, str) else row for row in rows]


def test_0003_says_the_cabinet_trials_recorded_before_started_with_the_door_ajar(empty_database_url):
    """Before 0003 the cabinet's door started 10 degrees ajar and no trial recorded it;
    now it starts closed. A replay of an old trial must start it ajar, as the trial
    ran: the migration writes start_angle_deg 10 into the cabinet trials (only), and
    the replay's start has the door there. A downgrade gives back what was there."""
    database.upgrade(empty_database_url, "0002")
    before = [("cabinet", {}), ("cabinet", {"open_angle_deg": 100.0}), ("banana", {})]
    _insert_trials(empty_database_url, before)

    database.upgrade(empty_database_url)

    assert _scene_options(empty_database_url) == [
        {"start_angle_deg": 10.0},
        {"open_angle_deg": 100.0, "start_angle_deg": 10.0},
        {},
    ]
    engine = database.make_engine(empty_database_url)
    with Session(engine) as session:
        old_cabinet = session.exec(select(Trial).where(col(Trial.task) == "cabinet")).first()
        (start,) = resimulate(old_cabinet, [{"tick": 0}])
    engine.dispose()
    assert start.task.progress["door_angle_deg"] == pytest.approx(10.0, abs=0.1)

    assert database.downgrade(empty_database_url, "0002") == "0002"
    assert _scene_options(empty_database_url) == [options for _, options in before]


def test_a_cabinet_trial_recorded_now_replays_with_the_door_closed_and_a_downgrade_says_so(
    empty_database_url,
):
    """A trial recorded after 0003 names no start (the door's is closed, the default);
    a downgrade to code that knows no start writes 0.0, which that code refuses,
    rather than leave it to replay the trial ajar."""
    database.upgrade(empty_database_url)
    _insert_trials(empty_database_url, [("cabinet", {})])
    engine = database.make_engine(empty_database_url)
    with Session(engine) as session:
        (start,) = resimulate(session.exec(select(Trial)).one(), [{"tick": 0}])
    engine.dispose()
    assert start.task.progress["door_angle_deg"] == pytest.approx(0.0, abs=0.1)

    database.downgrade(empty_database_url, "0002")
    assert _scene_options(empty_database_url) == [{"start_angle_deg": 0.0}]


def _columns(url, table):
    engine = database.make_engine(url)
    try:
        return {column["name"] for column in sa.inspect(engine).get_columns(table)}
    finally:
        engine.dispose()


def test_0004_gives_the_trials_there_no_first_target_entry_and_goes_back_down(empty_database_url):
    """A trial stored before 0004 (here under 0002) keeps every value and has first_target_entry_s NULL (its
    log is not read by a migration); a downgrade to 0002 drops the column, and nothing else."""
    database.upgrade(empty_database_url, "0002")
    columns_0002 = _columns(empty_database_url, "trial")
    engine = database.make_engine(empty_database_url)
    with engine.begin() as connection:
        _insert_study_and_participant(connection, "active")
        connection.execute(
            sa.text(
                "INSERT INTO trial (participant_id, preset_version, step_key, block, system, task, kind,"
                ' "index", attempt, seed, scene_options, modes, settings, started_at, ended_at, outcome,'
                " completion_time_s) VALUES (1, '1', 'b1-trial-1', 1, 'png', 'rotation', 'recorded', 1, 1, 5,"
                " '{}', '[]', '{}', '2026-01-01T00:00:00+00:00', '2026-01-01T00:00:09+00:00', 'success', 4.5)"
            )
        )
    engine.dispose()

    database.upgrade(empty_database_url)

    engine = database.make_engine(empty_database_url)
    with Session(engine) as session:
        assert session.exec(select(Trial.completion_time_s, Trial.first_target_entry_s)).one() == (4.5, None)
    engine.dispose()
    assert database.downgrade(empty_database_url, "0002") == "0002"
    assert _columns(empty_database_url, "trial") == columns_0002


def test_0005_gives_the_studies_there_no_contact_and_goes_back_down(empty_database_url):
    """A study stored before 0005 keeps every value and has no contact (its links wait for
    one, its consented participants go on); a contact set is stored whole (300 characters,
    beyond ASCII); a downgrade to 0004 drops the column, and nothing else."""
    database.upgrade(empty_database_url, "0004")
    columns_0004 = _columns(empty_database_url, "study")
    engine = database.make_engine(empty_database_url)
    with engine.begin() as connection:
        _insert_study_and_participant(connection, "active")
    engine.dispose()

    database.upgrade(empty_database_url)

    engine = database.make_engine(empty_database_url)
    longest = "é" * CONTACT_MAX
    with Session(engine) as session:
        study = session.exec(select(Study)).one()
        assert (study.name, study.seed, study.contact) == ("old", 1, None)
        study.contact = longest
        session.add(study)
        session.commit()
        session.expire_all()
        assert session.exec(select(Study.contact)).one() == longest
    engine.dispose()
    assert database.downgrade(empty_database_url, "0004") == "0004"
    assert _columns(empty_database_url, "study") == columns_0004


def test_a_revision_the_migrations_do_not_know_is_a_database_error(database_url):
    with pytest.raises(database.DatabaseError, match="cannot migrate"):
        database.upgrade(database_url, "9999")
    assert database.current_revision(database_url) == database.head_revision()


def test_the_migrations_form_one_line_with_one_head():
    scripts = ScriptDirectory.from_config(database.alembic_config())
    assert scripts.get_heads() == [database.head_revision()]
    assert [script.revision for script in scripts.walk_revisions("base", "heads")][-1] == "0001"


def test_no_migration_imports_the_application():
    """A migration spells its types in SQLAlchemy: a later change of study/ (or sqlmodel)
    must not change what an old migration does."""
    for path in sorted((database.MIGRATIONS_DIR / "versions").glob("[0-9]*.py")):
        imported = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module is not None:
                imported.add(node.module.split(".")[0])
        assert imported <= {"__future__", "collections", "sqlalchemy", "alembic"}, path.name


def test_the_migrations_ship_in_the_package():
    """An installed pointandgo migrates too: every folder of migrations/ is a package
    and every other file is package data (pyproject.toml)."""
    pyproject = tomllib.loads((database.MIGRATIONS_DIR.parent / "pyproject.toml").read_text())
    patterns = pyproject["tool"]["setuptools"]["package-data"]["migrations"]
    for path in database.MIGRATIONS_DIR.rglob("*"):
        if "__pycache__" in path.parts or path.is_dir():
            continue
        relative = path.relative_to(database.MIGRATIONS_DIR)
        if path.suffix == ".py":
            assert (path.parent / "__init__.py").is_file(), relative
        else:
            assert any(fnmatch.fnmatch(str(relative), pattern) for pattern in patterns), relative


@pytest.fixture
def migrations_copy(tmp_path, monkeypatch):
    """The migrations in a folder of the test's own, so that writing one leaves the
    project's untouched."""
    copy = tmp_path / "migrations"
    shutil.copytree(database.MIGRATIONS_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(database, "MIGRATIONS_DIR", copy)
    return copy


def test_db_revision_at_head_writes_a_migration_with_nothing_to_do(database_url, migrations_copy):
    number = f"{int(database.head_revision()) + 1:04d}"
    result = runner.invoke(app, ["db", "revision", "-m", "Add a note", "--url", database_url])

    assert result.exit_code == 0, result.output
    written = migrations_copy / "versions" / f"{number}_add_a_note.py"
    assert result.stdout.strip() == str(written)
    module = ast.parse(written.read_text())
    functions = {node.name: node for node in module.body if isinstance(node, ast.FunctionDef)}
    for name in ("upgrade", "downgrade"):
        assert [type(statement) for statement in functions[name].body] == [ast.Pass], name
    assert database.head_revision() == number


def test_db_revision_refuses_a_database_behind_head(empty_database_url, migrations_copy):
    result = runner.invoke(app, ["db", "revision", "-m", "Add a note", "--url", empty_database_url])

    assert result.exit_code == 2
    assert "run pointandgo db upgrade first" in result.stderr
    number = f"{int(database.head_revision()) + 1:04d}"
    assert not list((migrations_copy / "versions").glob(f"{number}*"))


FAILING_MIGRATION = """
import sqlalchemy as sa
from alembic import op

revision = "9000"
down_revision = "{head}"
branch_labels = None
depends_on = None


def upgrade():
    op.create_table("note", sa.Column("id", sa.Integer(), primary_key=True))
    op.add_column("study", sa.Column("note", sa.String(), nullable=True))
    op.execute("INSERT INTO no_such_table VALUES (1)")


def downgrade():
    pass
"""


def test_a_migration_that_fails_changes_nothing(database_url, migrations_copy):
    head = database.head_revision()
    (migrations_copy / "versions" / "9000_fails.py").write_text(FAILING_MIGRATION.replace("{head}", head))

    with pytest.raises(database.DatabaseError, match="refused the migration"):
        database.upgrade(database_url)

    assert database.current_revision(database_url) == head
    assert _table_names(database_url) == TABLES
    engine = database.make_engine(database_url)
    try:
        assert "note" not in {column["name"] for column in sa.inspect(engine).get_columns("study")}
    finally:
        engine.dispose()


def _insert_event(url, kind):
    """An event of trial 1 as a raw row."""
    engine = database.make_engine(url)
    try:
        with engine.begin() as connection:
            connection.execute(
                sa.text(
                    "INSERT INTO trial_event (trial_id, preset_version, tick, t, kind, detail)"
                    " VALUES (1, '1', 0, 0.0, :kind, '{\"wait_s\": 2.5}')"
                ),
                {"kind": kind},
            )
    finally:
        engine.dispose()


def _event_kinds(url):
    engine = database.make_engine(url)
    try:
        with engine.connect() as connection:
            return connection.execute(sa.text("SELECT kind FROM trial_event ORDER BY id")).scalars().all()
    finally:
        engine.dispose()


@pytest.mark.parametrize(("before", "kind"), [("0006", "view_shown"), ("0008", "slowed")])
def test_a_new_event_kind_is_refused_before_its_migration_and_goes_back_down(
    empty_database_url, before, kind
):
    """Before 0007 the events' kinds did not include view_shown, before 0009 slowed; after
    each they do, and the events there stay; a downgrade deletes the new kind's events,
    and refuses new ones."""
    database.upgrade(empty_database_url, before)
    _insert_trials(empty_database_url, [("banana", {})])
    _insert_event(empty_database_url, "start")
    with pytest.raises(sa.exc.IntegrityError):
        _insert_event(empty_database_url, kind)

    database.upgrade(empty_database_url)
    _insert_event(empty_database_url, kind)
    assert _event_kinds(empty_database_url) == ["start", kind]

    assert database.downgrade(empty_database_url, before) == before
    assert _event_kinds(empty_database_url) == ["start"]
    with pytest.raises(sa.exc.IntegrityError):
        _insert_event(empty_database_url, kind)


def _metrics_versions(url):
    engine = database.make_engine(url)
    try:
        with engine.connect() as connection:
            query = sa.text("SELECT task, metrics_version FROM trial ORDER BY id")
            return [tuple(row) for row in connection.execute(query)]
    finally:
        engine.dispose()


def test_0008_says_the_trials_there_counted_stalls_as_pauses_and_goes_back_down(empty_database_url):
    """The metrics of a trial stored before 0008 were counted with stalls as a neutral
    stick: it is marked version 1, a trial without metrics nothing; a downgrade to 0007
    drops the column, and nothing else."""
    database.upgrade(empty_database_url, "0007")
    columns_0007 = _columns(empty_database_url, "trial")
    _insert_trials(empty_database_url, [("banana", {}), ("cereal", {})])
    engine = database.make_engine(empty_database_url)
    with engine.begin() as connection:
        connection.execute(sa.text("UPDATE trial SET pauses = 3 WHERE task = 'banana'"))
    engine.dispose()

    database.upgrade(empty_database_url)
    assert _metrics_versions(empty_database_url) == [("banana", 1), ("cereal", None)]

    assert database.downgrade(empty_database_url, "0007") == "0007"
    assert _columns(empty_database_url, "trial") == columns_0007
