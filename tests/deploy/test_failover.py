"""Participants split over two app instances on one database, one instance killed in the
middle of their trials: what it ran is interrupted by the other once its heartbeat has
expired, its participants (their pages, the bots, waiting as the page does for the
participant API to say the run was cut off) run the interrupted step again on the
instance left, the other instance's participants go on untouched, and every trial,
answer and tick is in the database once."""

from __future__ import annotations

import collections
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import pytest

from server.trials.runner import instance_gone
from tests.deploy.conftest import BOT_LINE_WITHIN_S, bot_lines, create_study
from tests.deploy.stack import ROOT, Stack, run

PER_INSTANCE = 2
"""Participants of each instance."""
ENROLLED = 12
"""Participants made, of whom PER_INSTANCE of each instance are driven: with rendezvous
hashing, fewer than two of 12 on one of two instances has p = 13 / 4096."""
RUNNING_FOR_S = 2.0
"""Each driven participant's trial has this much simulated time stored when the instance is killed."""
EXPIRY_S = 10.0
"""POINTANDGO_INSTANCE_EXPIRY_S's default: the killed instance's trials are interrupted after it."""
WITHIN_S = 120.0


@dataclass
class Bot:
    token: str
    link: str
    process: subprocess.Popen | None = None
    lines: list[dict] = field(default_factory=list)

    def start(self, stack: Stack) -> None:
        command = [
            sys.executable,
            "-m",
            "server.cli",
            "bot",
            self.link,
            "--json",
            "--seed",
            "5",
            "--speed",
            "4",
        ]
        self.process = subprocess.Popen(
            command,
            cwd=ROOT,
            env={**os.environ, "SSL_CERT_FILE": str(stack.ca_file)},
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self._queue = bot_lines(self.process)

    def read(self) -> None:
        """The lines it has printed so far."""
        while not self._queue.empty():
            line = self._queue.get_nowait()
            if line is not None:
                self.lines.append(line)

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(signal.SIGKILL)
            self.process.wait(timeout=30)
        self.read()


@pytest.fixture(scope="module")
def split(stack: Stack) -> Iterator[tuple[dict[str, str], dict[str, list[Bot]]]]:
    """Two app instances (name -> container) and, for each, PER_INSTANCE participants whose
    requests the proxy sends there."""
    stack.up(apps=2)
    bots: list[Bot] = []
    try:
        containers = stack.containers("app")
        instances = {stack.inspect(c)["Config"]["Hostname"]: c for c in containers}
        _, links = create_study(stack, participants=ENROLLED)
        for link in links:
            assert stack.request("GET", "/api/p/" + link.rsplit("/", 1)[1]).status == 200
        where = collections.defaultdict(list)
        for name, container in instances.items():
            for link in links:
                token = link.rsplit("/", 1)[1]
                if f"/api/p/{token} " in stack.logs(container):
                    where[name].append(Bot(token, link))
        assert all(len(where[name]) >= PER_INSTANCE for name in instances), where
        chosen = {name: where[name][:PER_INSTANCE] for name in instances}
        bots = [bot for group in chosen.values() for bot in group]
        yield instances, chosen
    finally:
        for bot in bots:
            bot.stop()
        stack.up(apps=1)


def _running(stack: Stack, token: str) -> tuple[int, str, float] | None:
    """The participant's running practice or recorded trial: (id, instance, simulated
    seconds stored). Not a tutorial's free practice: the participant's Continue ends that
    one, as abandoned, however it was cut off, and its step does not run again."""
    rows = stack.psql(
        "SELECT t.id, t.instance, coalesce(max(b.t_last), 0) FROM trial t"
        " JOIN participant p ON p.id = t.participant_id LEFT JOIN tick_batch b ON b.trial_id = t.id"
        f" WHERE p.token = '{token}' AND t.outcome = 'running' AND t.kind <> 'free'"
        " GROUP BY t.id, t.instance"
    )
    return None if not rows else (int(rows[0][0]), rows[0][1], float(rows[0][2]))


def _until(condition, what: str, timeout_s: float = WITHIN_S):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.5)
    raise AssertionError(f"not within {timeout_s} s: {what}")


def test_a_killed_instances_participants_run_again_on_the_other(stack: Stack, split):
    instances, chosen = split
    victim, survivor = sorted(instances)
    for group in chosen.values():
        for bot in group:
            bot.start(stack)
    running = {}
    for name, group in chosen.items():
        for bot in group:
            found = _until(
                lambda bot=bot: (r := _running(stack, bot.token)) and r[2] >= RUNNING_FOR_S and r,
                f"a trial of {bot.token[:6]} with {RUNNING_FOR_S} s stored",
                timeout_s=BOT_LINE_WITHIN_S * 2,
            )
            assert found[1] == name, "a participant's trial runs on the instance their requests reach"
            running[bot.token] = found
    run(["docker", "kill", instances[victim]])
    killed_at = time.monotonic()

    for bot in chosen[victim]:
        trial_id = running[bot.token][0]
        ((outcome, reason),) = _until(
            lambda trial_id=trial_id: (
                (rows := stack.psql(f"SELECT outcome, outcome_reason FROM trial WHERE id = {trial_id}"))
                and rows[0][0] != "running"
                and rows
            ),
            f"trial {trial_id} interrupted",
        )
        assert (outcome, reason) == ("interrupted", instance_gone(victim))
        ((reached,),) = stack.psql(f"SELECT max(t_last) FROM tick_batch WHERE trial_id = {trial_id}")
        assert float(reached) >= running[bot.token][2], "what it recorded before the kill is kept"
    assert time.monotonic() - killed_at >= EXPIRY_S - 1.0, "not before the heartbeat expired"

    for bot in chosen[survivor]:  # untouched: its first trial runs on, or ended by its own rules
        assert bot.process.poll() is None, "the survivor's bots go on"
        ((outcome, reason),) = stack.psql(
            f"SELECT outcome, coalesce(outcome_reason, '') FROM trial WHERE id = {running[bot.token][0]}"
        )
        assert outcome != "interrupted", reason
    for bot in chosen[victim]:  # its participants' connections dropped: they waited, and go on
        assert bot.process.poll() is None, "a participant whose instance died goes on by itself"
        again = _until(
            lambda bot=bot: (r := _running(stack, bot.token)) and r[0] != running[bot.token][0] and r,
            f"a new trial of {bot.token[:6]}",
        )
        assert again[1] == survivor
        ((step, attempt),) = stack.psql(f"SELECT step_key, attempt FROM trial WHERE id = {again[0]}")
        ((first_step, first_attempt),) = stack.psql(
            f"SELECT step_key, attempt FROM trial WHERE id = {running[bot.token][0]}"
        )
        assert (step, int(attempt)) == (first_step, int(first_attempt) + 1), "the interrupted step again"

    for group in chosen.values():
        for bot in group:
            bot.stop()
    _check_stored(stack, [bot for group in chosen.values() for bot in group])


def _check_stored(stack: Stack, bots: list[Bot]) -> None:
    """Every trial that ended has every tick once, its batches numbered without a gap;
    every answer a bot gave is stored once, as it gave it."""
    tokens = ", ".join(f"'{bot.token}'" for bot in bots)
    trials = stack.psql(
        "SELECT t.id, t.outcome, t.ticks, count(b.id), coalesce(sum(b.n_ticks), 0),"
        " coalesce(max(b.seq), -1), count(DISTINCT b.seq) FROM trial t"
        " JOIN participant p ON p.id = t.participant_id LEFT JOIN tick_batch b ON b.trial_id = t.id"
        f" WHERE p.token IN ({tokens}) GROUP BY t.id, t.outcome, t.ticks"
    )
    assert trials
    for trial_id, outcome, ticks, batches, stored, last_seq, distinct in trials:
        assert int(batches) == int(last_seq) + 1 == int(distinct), (
            f"trial {trial_id}: its batches numbered 0.."
        )
        if outcome != "running" and ticks:
            assert int(ticks) == int(stored), f"trial {trial_id} ({outcome}): {ticks} ticks, {stored} stored"
    for bot in bots:
        answered = {line["step"]: line["answers"] for line in bot.lines if "answers" in line}
        rows = stack.psql(
            "SELECT r.step_key, r.answers FROM response r JOIN participant p ON p.id = r.participant_id"
            f" WHERE p.token = '{bot.token}'"
        )
        stored_answers = collections.Counter(step for step, _ in rows)
        assert all(count == 1 for count in stored_answers.values()), stored_answers
        for step, text in rows:
            if step in answered:  # as given; what the bot left out is stored empty
                stored = json.loads(text)
                given = answered[step]
                assert {key: stored[key] for key in given} == given, step
                assert all(stored[key] is None for key in stored.keys() - given.keys()), step
        kept = {step for step in answered if step == "about-you" or step.endswith(("-tlx", "-likert"))}
        assert kept <= set(stored_answers), "each questionnaire answered is stored"
