"""The migrations: an empty database to head on SQLite and PostgreSQL, the schema they
make is the one study/storage/tables.py declares, and back down to an empty database."""

import ast
import fnmatch
import shutil
import tomllib

import pytest
import sqlalchemy as sa
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlmodel import Session, SQLModel, select
from typer.testing import CliRunner

from server.cli import app
from study.storage import database
from study.storage.tables import Participant, Study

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
}
NEW_IN_0002 = {"experimenter", "admin_session", "audit_entry", "participant_note"}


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


def test_0002_keeps_the_rows_there_and_gives_them_the_new_columns_defaults(empty_database_url):
    """Rows made under 0001 get redo_steps [] and demo false; a downgrade to 0001 gives back
    the participant table with every constraint it had."""
    database.upgrade(empty_database_url, "0001")
    checks_0001 = _check_constraints(empty_database_url, "participant")
    engine = database.make_engine(empty_database_url)
    with engine.begin() as connection:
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
                " 0, '[]', '[]', 0.1, 1.0, 0, 'enrolled', '2026-01-01T00:00:00+00:00')"
            )
        )
    engine.dispose()

    database.upgrade(empty_database_url)

    engine = database.make_engine(empty_database_url)
    with Session(engine) as session:
        assert session.exec(select(Study.demo)).one() is False
        assert session.exec(select(Participant.redo_steps, Participant.data_deleted_at)).one() == ([], None)
    engine.dispose()
    assert database.downgrade(empty_database_url, "0001") == "0001"
    assert _check_constraints(empty_database_url, "participant").keys() == checks_0001.keys()
    assert _table_names(empty_database_url) == TABLES - NEW_IN_0002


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
