"""Logins are limited per account name and per client address, in a moving window:
past a limit the answer is 429 with when to try again (Retry-After), before any
password is checked, and a login succeeds again once the window has moved on; a success
starts its account's count again. A name
with no account is counted like one with, so the answers do not tell them apart.

The limiter's clock is the test's (`clock`): the window passes when the test says so,
however long the argon2 checks take on a busy machine."""

from __future__ import annotations

import re
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import limits.storage.memory
import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session, func, select

from server.settings import Settings
from server.webapp.app import create_app
from server.webapp.routes.admin import login as login_routes
from server.webapp.security import rate_limits
from server.webapp.security.rate_limits import LoginLimiter
from study.storage.tables import AuditEntry
from tests.server.admin import log_in

WINDOW_S = 60


class Clock:
    """Stands in for the time module where the limiter reads the time."""

    def __init__(self) -> None:
        self.now_s = time.time()

    def time(self) -> float:
        return self.now_s

    def advance(self, seconds: float) -> None:
        self.now_s += seconds


@pytest.fixture(autouse=True)
def clock(monkeypatch) -> Clock:
    made = Clock()
    monkeypatch.setattr(limits.storage.memory, "time", made)
    monkeypatch.setattr(rate_limits, "time", made)
    return made


WRONG = "certainly not the password"


def _app(database_url, *, per_account, per_address):
    settings = Settings(
        viewer=False,
        database_url=database_url,
        login_failures_per_account=per_account,
        login_failures_per_address=per_address,
        login_failure_window_s=WINDOW_S,
    )
    return create_app(settings)


def _from(app, address: str) -> TestClient:
    return TestClient(app, client=(address, 50000))


def _refused(response) -> float:
    """The wait a 429 names [s], checked against its words."""
    assert response.status_code == 429, response.text
    wait_s = int(response.headers["Retry-After"])
    assert 1 <= wait_s <= WINDOW_S
    assert re.search(rf"try again in {wait_s} seconds \(at \d\d:\d\d:\d\d UTC\)", response.text)
    return wait_s


def _audited(engine, action) -> int:
    with Session(engine) as session:
        return session.exec(select(func.count()).where(AuditEntry.action == action)).one()


def test_past_the_accounts_limit_even_the_right_password_waits_for_the_window(
    database_url, experimenter, engine, clock
):
    app = _app(database_url, per_account=3, per_address=100)
    client = _from(app, "10.0.0.1")
    for _ in range(3):
        assert log_in(client, experimenter.name, WRONG).status_code == 401

    refused = log_in(client, experimenter.name, experimenter.password)
    wait_s = _refused(refused)
    other_address = log_in(_from(app, "10.0.0.2"), experimenter.name, experimenter.password)
    assert other_address.status_code == 429  # the account's limit, from anywhere
    assert _audited(engine, "login") == 0
    assert _audited(engine, "login.failed") == 3  # refusals are not checked, nor audited

    assert wait_s == WINDOW_S  # the clock stood still: the first failure leaves in a whole window
    clock.advance(wait_s - 1)
    assert log_in(client, experimenter.name, experimenter.password).status_code == 429
    clock.advance(1.5)  # past the window (Retry-After is rounded up to whole seconds)
    assert log_in(client, experimenter.name, experimenter.password).status_code == 303


def test_past_the_addresss_limit_no_name_is_tried_from_it(database_url, experimenter):
    app = _app(database_url, per_account=100, per_address=3)
    crowded = _from(app, "10.0.0.1")
    for name in ("carol", "dave", "erin"):
        assert log_in(crowded, name, WRONG).status_code == 401

    _refused(log_in(crowded, experimenter.name, experimenter.password))
    assert log_in(_from(app, "10.0.0.2"), experimenter.name, experimenter.password).status_code == 303


def test_a_name_without_an_account_is_limited_like_one_with(database_url, experimenter):
    app = _app(database_url, per_account=2, per_address=100)
    answers = {}
    for name in (experimenter.name, "nobody"):
        client = _from(app, f"10.0.1.{len(answers)}")
        codes = [log_in(client, name, WRONG).status_code for _ in range(3)]
        answers[name] = codes

    assert answers[experimenter.name] == answers["nobody"] == [401, 401, 429]


def test_a_success_starts_the_accounts_count_again(database_url, experimenter):
    app = _app(database_url, per_account=3, per_address=100)
    client = _from(app, "10.0.0.1")
    for _ in range(2):
        log_in(client, experimenter.name, WRONG)
    assert log_in(client, experimenter.name, experimenter.password).status_code == 303
    client.cookies.clear()

    codes = [log_in(client, experimenter.name, WRONG).status_code for _ in range(3)]

    assert codes == [401, 401, 401]


def test_a_refused_login_checks_no_password(database_url, experimenter, monkeypatch):
    app = _app(database_url, per_account=1, per_address=100)
    client = _from(app, "10.0.0.1")
    log_in(client, experimenter.name, WRONG)
    checked = []
    monkeypatch.setattr(login_routes, "authenticate", lambda *args: checked.append(args))

    assert log_in(client, experimenter.name, experimenter.password).status_code == 429
    assert checked == []


@pytest.mark.parametrize("setting", ["login_failures_per_account", "login_failures_per_address"])
def test_the_limits_are_at_least_one(setting):
    with pytest.raises(ValueError, match=setting):
        Settings(**{setting: 0})


def test_attempts_sent_at_once_cannot_pass_the_limit_together():
    """Each attempt is counted before its check: of 40 at once, as many as the limit get through."""
    limiter = LoginLimiter(per_account=5, per_address=1000, window_s=60)
    start = threading.Barrier(40)

    def attempt(n: int) -> bool:
        start.wait()
        return limiter.attempt("alice", f"10.0.0.{n}") is None

    with ThreadPoolExecutor(max_workers=40) as pool:
        admitted = sum(pool.map(attempt, range(40)))

    assert admitted == 5
