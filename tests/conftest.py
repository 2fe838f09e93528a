"""Test-wide set-up."""

import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
import sqlalchemy as sa
from hypothesis import settings

from study.storage.database import make_engine
from tests import databases

# MuJoCo chooses its OpenGL backend at first import; offscreen rendering on a
# machine without a display needs EGL (.ci/run installs Debian's libegl1 and
# libgl1-mesa-dri). Must run before any test module imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")

# No test touches ./data nor a database of the environment: Settings() (and every
# server a test starts, which inherits the variable) use a SQLite file of this run,
# migrated at the start of the session (_default_database). Set at import, before
# any test module makes a Settings.
_DEFAULT_DATABASE_FOLDER = Path(tempfile.mkdtemp(prefix="pointandgo-tests-"))
os.environ["POINTANDGO_DATABASE_URL"] = databases.sqlite_url(_DEFAULT_DATABASE_FOLDER / "pointandgo.db")

# Property tests that simulate: a few examples each in CI, many on demand
# (HYPOTHESIS_PROFILE=thorough). No deadline: a simulated example takes ~0.1 s.
# In CI the draws are the same every run (derandomize): a run is red or green by
# the code, never by the luck of the draw; the thorough profile explores, and
# each property also has fixed @example cases for the bugs it must catch.
settings.register_profile("ci", max_examples=12, deadline=None, derandomize=True)
settings.register_profile("thorough", max_examples=80, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def sqlite_template(tmp_path_factory) -> Path:
    """A SQLite file migrated to head, copied for each test that needs one."""
    return databases.migrated_sqlite_template(tmp_path_factory.mktemp("template") / "head.db")


@pytest.fixture(scope="session")
def postgresql_template() -> Iterator[str]:
    """The name of a PostgreSQL database migrated to head, cloned for each test. Its
    name, like every test database's, says which process owns it: what a killed run
    left is dropped as the next run makes its first (tests/databases.py)."""
    databases.require_postgresql()
    name = databases.migrated_postgresql_template()
    yield name
    databases.wait_for_drops()
    databases.drop_postgresql_database(name)


@pytest.fixture(scope="session", autouse=True)
def _default_database(sqlite_template) -> Iterator[str]:
    """The database of Settings() in tests: at head, shared by the session. A test that
    reads or writes rows uses `database_url` or `engine` instead, its own database."""
    url = databases.copy_sqlite(sqlite_template, _DEFAULT_DATABASE_FOLDER / "pointandgo.db")
    yield url
    shutil.rmtree(_DEFAULT_DATABASE_FOLDER, ignore_errors=True)


@pytest.fixture(params=databases.BACKENDS)
def database_url(request, tmp_path) -> Iterator[str]:
    """The URL of a database of this test's own, at head (the newest schema): a SQLite
    file, or a PostgreSQL database dropped after the test (on a thread of its own, while
    the next tests run)."""
    if request.param == "sqlite":
        yield databases.copy_sqlite(request.getfixturevalue("sqlite_template"), tmp_path / "study.db")
        return
    name = databases.unique_name()
    yield databases.create_postgresql_database(name, template=request.getfixturevalue("postgresql_template"))
    databases.drop_postgresql_database_later(name)


@pytest.fixture(scope="module", params=databases.BACKENDS)
def module_database_url(request, tmp_path_factory) -> Iterator[str]:
    """Like `database_url`, but one database for the module's tests that share what it
    holds (made once by a module fixture) and only read it."""
    if request.param == "sqlite":
        folder = tmp_path_factory.mktemp("module-database")
        yield databases.copy_sqlite(request.getfixturevalue("sqlite_template"), folder / "study.db")
        return
    name = databases.unique_name()
    yield databases.create_postgresql_database(name, template=request.getfixturevalue("postgresql_template"))
    databases.drop_postgresql_database(name)


@pytest.fixture(params=databases.BACKENDS)
def empty_database_url(request, tmp_path) -> Iterator[str]:
    """The URL of an empty database of this test's own (no table: never migrated)."""
    if request.param == "sqlite":
        yield databases.sqlite_url(tmp_path / "empty.db")
        return
    databases.require_postgresql()
    name = databases.unique_name()
    yield databases.create_postgresql_database(name)
    databases.drop_postgresql_database_later(name)


@pytest.fixture
def engine(database_url) -> Iterator[sa.Engine]:
    """An engine on this test's own database, at head."""
    made = make_engine(database_url)
    yield made
    made.dispose()


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "long: a module of over 20 s of a worker's time, scheduled before the others"
    )
    config.addinivalue_line("markers", "sqlite_only: its PostgreSQL cases are not run (tests/databases.py)")
    config.addinivalue_line("markers", "both_databases: run on both in a sqlite_only module")


def pytest_collection_modifyitems(config, items):
    """The modules marked ``long`` first, each kept whole and in its order. dev.py test
    hands whole modules to its workers in this order (--dist loadfile
    --no-loadscope-reorder): a module of two minutes handed out last (xdist's own order
    is by the number of tests, and these have few) left the other worker idle for up to
    as long at the end. The PostgreSQL cases of the modules marked ``sqlite_only``
    (tests/databases.py ``ON_SQLITE``) are deselected, but for the tests marked
    ``both_databases`` (``ON_BOTH``)."""
    left_out = [item for item in items if _sqlite_only(item) and _on_postgresql(item)]
    if left_out:
        config.hook.pytest_deselected(items=left_out)
        dropped = set(left_out)
        items[:] = [item for item in items if item not in dropped]
    items.sort(key=lambda item: item.get_closest_marker("long") is None)


def _sqlite_only(item) -> bool:
    return bool(item.get_closest_marker("sqlite_only")) and not item.get_closest_marker("both_databases")


def _on_postgresql(item) -> bool:
    params = getattr(item, "callspec", None)
    return params is not None and "postgresql" in params.params.values()
