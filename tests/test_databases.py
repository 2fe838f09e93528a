"""The tests' PostgreSQL databases: what a killed test run leaves is dropped when the
next one starts, and what a running one (a concurrent run, an xdist worker) owns is not."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests import databases

ROOT = Path(__file__).resolve().parent.parent

OWNER = """
import sys, time
from tests import databases
template = databases.unique_name("template_")
databases.create_postgresql_database(template)
copy = databases.unique_name()
databases.create_postgresql_database(copy, template=template)
print(template, copy, flush=True)
time.sleep(600)
"""
"""A test run's process as the fixtures make it: a template and a test's copy of it."""

NEXT_RUN = """
from tests import databases
databases.unique_name()
"""
"""A test run's start: its first database name (nothing is made)."""

START_TIMEOUT_S = 60.0
"""A Python that imports tests.databases (SQLAlchemy, alembic) on a loaded machine."""
RELEASE_TIMEOUT_S = 30.0
"""PostgreSQL ends a killed client's backend (and frees its lock) when it sees the
socket close: within milliseconds here; a new run starts well after."""


def _python(code: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, text=True)


def _next_run_starts() -> set[str]:
    """Start a test run (its first database name), then the test databases there are."""
    subprocess.run([sys.executable, "-c", NEXT_RUN], cwd=ROOT, check=True, timeout=START_TIMEOUT_S)
    return set(databases.existing_names())


def test_a_killed_runs_databases_are_dropped_at_the_next_start_and_a_live_ones_kept():
    databases.require_postgresql()
    killed, live = _python(OWNER), _python(OWNER)
    killed_names: list[str] = []
    live_names: list[str] = []
    try:
        killed_names = killed.stdout.readline().split()
        live_names = live.stdout.readline().split()
        assert len(killed_names) == len(live_names) == 2, "both made their template and a copy"
        assert set(killed_names + live_names) <= set(databases.existing_names())
        os.kill(killed.pid, signal.SIGKILL)  # no teardown runs
        killed.wait()

        # Each start is a new run; the first after PostgreSQL has seen the kill drops them.
        deadline = time.monotonic() + RELEASE_TIMEOUT_S
        while not (left := _next_run_starts()).isdisjoint(killed_names) and time.monotonic() < deadline:
            pass
        assert left.isdisjoint(killed_names), "the killed run's template and test database are dropped"
        assert set(live_names) <= left, "a running owner's are kept, though nothing is connected to them"
        assert live.poll() is None
    finally:
        for process in (killed, live):
            process.kill()
            process.wait()
        for name in killed_names + live_names:
            databases.drop_postgresql_database(name)
