"""The deployment tests: docker-compose.yml's stack of real containers (PostgreSQL, the
migrations, the app, Caddy), reached through the proxy on loopback as a participant's
browser and an experimenter would reach it.

They need Docker and the images that `python3 dev.py test-deploy` builds, and take
minutes, so the project's `pytest` run leaves this folder out: its modules are collected
only when DEPLOY_TESTS=1, which dev.py test-deploy sets."""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import pytest

from tests.deploy.stack import ROOT, Stack

ENABLED = os.environ.get("DEPLOY_TESTS") == "1"
collect_ignore_glob = [] if ENABLED else ["test_*.py"]

BOT_LINE_WITHIN_S = 90.0
"""The bot's next line comes within this long [s]: a step's answer, or a trial's end (the
tutorial's free practice takes the bot a few seconds)."""
HELD_OPEN_S = 20.0
"""The practice trial's socket is held open through the proxy this long of simulated time
[s] before the bot is stopped: longer than the proxy's header and body timeouts (10 s,
deploy/Caddyfile), which an upgraded websocket must outlive."""
ENDED_WITHIN_S = 60.0
"""A trial whose page has gone is interrupted within this [s]: the server's reconnect grace
(15 s, POINTANDGO_TRIAL_RECONNECT_GRACE_S) and a margin."""
CONTACT = "The deployment test, lab@example.org"
MODULE_ORDER = (
    "test_stack",
    "test_production",
    "test_https",
    "test_participant",
    "test_backup",
    "test_restart",
    "test_two_instances",
    "test_failover",
)
"""The modules share one stack: those that take it down and up again, or scale it, last."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The hook sees every test of a run (a conftest's hooks are not the folder's alone),
    so it orders only a deployment run."""
    if not ENABLED:
        return

    def place(item: pytest.Item) -> int:
        name = item.module.__name__.rsplit(".", 1)[-1] if item.module else ""
        return MODULE_ORDER.index(name) if name in MODULE_ORDER else len(MODULE_ORDER)

    items.sort(key=place)  # stable: a module's tests keep their order


@pytest.fixture(scope="session")
def stack(tmp_path_factory) -> Iterator[Stack]:
    """The stack, up with one app instance and healthy; taken down with its volumes after
    the session (its logs kept in the session's temporary folder)."""
    folder = tmp_path_factory.mktemp("deploy")
    made = Stack.make(folder)
    try:
        made.up()
        yield made
    finally:
        made.save_logs(folder / "logs")
        print(f"\nthe deployment's logs: {folder / 'logs'}")
        made.down(volumes=True)


@dataclass
class Visit:
    """A participant made through the CLI in the app's container and driven by `pointandgo
    bot` on this machine, through the proxy."""

    study: int
    token: str
    link: str
    lines: list[dict] = field(default_factory=list)
    """The bot's JSON lines, up to its first trial's."""
    first_trial: int = 0
    """The id of the bot's first trial run (its tutorial's free practice)."""
    held_trial: int = 0
    """The id of the trial that was running when the bot was stopped (held past HELD_OPEN_S)."""


@pytest.fixture(scope="session")
def visit(stack: Stack) -> Visit:
    """A participant of the paper's study who did its first steps and its tutorial's free
    practice, then stayed HELD_OPEN_S in the practice trial after it and left (the bot
    stopped). Returned once the database holds no trial of theirs still running."""
    study, (link,) = create_study(stack, participants=1)
    visit = Visit(study, link.rsplit("/", 1)[1], link)
    bot = subprocess.Popen(
        [sys.executable, "-m", "server.cli", "bot", visit.link, "--json", "--seed", "3", "--speed", "4"],
        cwd=ROOT,
        env={**os.environ, "SSL_CERT_FILE": str(stack.ca_file)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        lines = bot_lines(bot)
        while not visit.first_trial:
            line = lines.get(timeout=BOT_LINE_WITHIN_S)
            assert line is not None, f"the bot ended: {bot.wait(timeout=30)} {bot.stderr.read()[-2000:]}"
            visit.lines.append(line)
            visit.first_trial = line.get("trial", 0) if "outcome" in line else 0
        visit.held_trial = _trial_held_open(stack, visit, HELD_OPEN_S)
    finally:
        bot.send_signal(signal.SIGKILL)
        bot.wait(timeout=30)
    _until_nothing_runs(stack, visit)
    return visit


def create_study(stack: Stack, participants: int) -> tuple[int, list[str]]:
    """A study of the paper's preset made with the CLI in an app container: its id and
    its participants' links (the proxy's address)."""
    created = stack.exec(
        "app",
        *("pointandgo", "study", "create", "--preset", "paper-user-study"),
        *("--participants", str(participants), "--contact", CONTACT, "--base-url", stack.base_url, "--json"),
    )
    made = json.loads(created.splitlines()[-1])
    return made["study"], [participant["link"] for participant in made["participants"]]


def bot_lines(bot: subprocess.Popen) -> queue.Queue:
    """The bot's JSON lines as they come (None once its output ends), read in a thread."""
    lines: queue.Queue = queue.Queue()

    def read() -> None:
        assert bot.stdout is not None
        for text in bot.stdout:
            lines.put(json.loads(text))
        lines.put(None)

    threading.Thread(target=read, daemon=True).start()
    return lines


def _trial_held_open(stack: Stack, visit: Visit, seconds: float) -> int:
    """The id of the participant's running trial once its stored ticks reach ``seconds``."""
    query = (
        "SELECT t.id, coalesce(max(b.t_last), 0) FROM trial t JOIN participant p ON p.id = t.participant_id"
        f" LEFT JOIN tick_batch b ON b.trial_id = t.id WHERE p.token = '{visit.token}'"
        " AND t.outcome = 'running' GROUP BY t.id"
    )
    deadline = time.monotonic() + seconds * 4 + BOT_LINE_WITHIN_S
    while time.monotonic() < deadline:
        for trial, reached in stack.psql(query):
            if float(reached) >= seconds:
                return int(trial)
        time.sleep(1.0)
    raise AssertionError(f"no trial of the bot's reached {seconds} s: {stack.psql(query)}")


def _until_nothing_runs(stack: Stack, visit: Visit) -> None:
    query = (
        "SELECT count(*) FROM trial t JOIN participant p ON p.id = t.participant_id"
        f" WHERE p.token = '{visit.token}' AND t.outcome = 'running'"
    )
    deadline = time.monotonic() + ENDED_WITHIN_S
    while stack.psql(query) != [["0"]]:
        assert time.monotonic() < deadline, f"a trial still runs {ENDED_WITHIN_S} s after the bot left"
        time.sleep(1.0)
