"""A trial this server opened, whose end could not be stored, is never reopened
(issue 17, item 24): its live entry is gone while its row still says running; the
next start stores it interrupted and runs the step again as the next attempt, with
a new seed (the participant has seen the first start pose). Reopening it with the
same attempt and seed would run one attempt twice, its second log appended to the
first. Real database (SQLite and PostgreSQL), real live sessions."""

from __future__ import annotations

import threading
import time

import pytest
from sqlalchemy.exc import OperationalError

import server.trials.runner as runner_module
from server.settings import Settings
from server.trials.runner import NOT_STORED, TrialRunner
from study.participants.progress import finish_trial as real_finish_trial
from tests.server.test_trial_runner import GRACE_S, _participant, _trial, _trials, running_trials
from tests.waiting import until


@pytest.fixture
def runner(engine, database_url, monkeypatch):
    """A runner whose ends do not wait for a database away: it stays away here, longer
    than any patience (tests/server/test_trial_runner.py has the end that waits)."""
    monkeypatch.setattr(runner_module, "STORE_PATIENCE_S", 0.0)
    settings = Settings(
        viewer=False, max_sessions=2, database_url=database_url, trial_reconnect_grace_s=GRACE_S
    )
    with running_trials(engine, settings) as trials:
        yield trials


def _end_not_stored(caplog) -> bool:
    return any("could not be stored" in record.getMessage() for record in caplog.records)


def test_a_trial_whose_end_could_not_be_stored_runs_again_as_a_new_attempt(
    engine, runner, monkeypatch, caplog
):
    token = _participant(engine)
    first = runner.start(token, "b1-trial-1")
    first_id = first.trial.trial_id

    def database_away(*args, **kwargs):
        raise OperationalError("UPDATE trial", {}, Exception("the database went away"))

    monkeypatch.setattr(runner_module, "finish_trial", database_away)
    now = time.monotonic()
    runner.watch(lambda _token: False, now_s=now)  # its page went, and stayed away
    runner.watch(lambda _token: False, now_s=now + GRACE_S + 1.0)
    until(lambda: _end_not_stored(caplog), timeout_s=20.0)  # the runner logs it, and lets the trial go
    assert first.ended
    assert runner.live(token) is None
    assert _trial(engine, first_id).outcome == "running", "its end was not stored"
    monkeypatch.undo()

    again = runner.start(token, "b1-trial-1")
    assert again is not first
    trials = _trials(engine, token)
    assert [trial.attempt for trial in trials] == [1, 2], "the first trial reopened, not run again"
    before, after = trials
    assert before.id == first_id
    assert (before.outcome, before.outcome_reason) == ("interrupted", NOT_STORED)
    assert again.trial.trial_id == after.id != first_id, "a new trial, not the first reopened"
    assert (after.attempt, after.outcome) == (before.attempt + 1, "running")
    assert after.seed != before.seed, "a new start pose"
    assert again.trial.seed == after.seed


def test_a_start_that_waited_for_an_end_that_failed_to_store_runs_the_next_attempt(
    engine, runner, monkeypatch, caplog
):
    """A start arriving while the trial's end is being stored waits for it; when that
    store fails, the start stores the trial interrupted itself and runs attempt 2 (it
    used to give up after two looks, with a RuntimeError: a 500 to the participant)."""
    token = _participant(engine)
    first = runner.start(token, "b1-trial-1")
    release, storing, looked = threading.Event(), threading.Event(), threading.Event()
    real_start_trial = runner_module.start_trial

    def database_away_slowly(*args, **kwargs):
        storing.set()
        release.wait(timeout=30.0)
        raise OperationalError("UPDATE trial", {}, Exception("the database went away"))

    def start_trial_seen(*args, **kwargs):
        trial = real_start_trial(*args, **kwargs)
        looked.set()
        return trial

    monkeypatch.setattr(runner_module, "finish_trial", database_away_slowly)
    monkeypatch.setattr(runner_module, "start_trial", start_trial_seen)
    now = time.monotonic()
    runner.watch(lambda _token: False, now_s=now)
    runner.watch(lambda _token: False, now_s=now + GRACE_S + 1.0)  # its end is being stored
    assert storing.wait(timeout=20.0)
    started: list[object] = []
    starter = threading.Thread(target=lambda: started.append(_start_or_error(runner, token)))
    starter.start()
    assert looked.wait(timeout=20.0)
    time.sleep(0.2)  # the start is waiting for the end being stored
    monkeypatch.setattr(runner_module, "finish_trial", real_finish_trial)
    release.set()
    starter.join(timeout=60.0)
    assert not starter.is_alive()
    (again,) = started
    assert not isinstance(again, Exception), f"the start failed: {again!r}"
    trials = _trials(engine, token)
    assert [(trial.attempt, trial.outcome) for trial in trials] == [(1, "interrupted"), (2, "running")]
    assert trials[0].outcome_reason == NOT_STORED
    assert again is not first


def _start_or_error(runner: TrialRunner, token: str) -> object:
    try:
        return runner.start(token, "b1-trial-1")
    except Exception as error:
        return error
