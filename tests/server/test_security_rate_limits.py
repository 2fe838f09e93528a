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


def _app(database_url, *, per_account, per_address, per_server=1000):
    settings = Settings(
        viewer=False,
        database_url=database_url,
        login_failures_per_account=per_account,
        login_failures_per_address=per_address,
        login_failures_per_server=per_server,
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


def test_past_the_addresss_limit_no_name_is_tried_from_it_for_the_whole_window(
    database_url, experimenter, clock
):
    app = _app(database_url, per_account=100, per_address=3)
    crowded = _from(app, "10.0.0.1")
    for name in ("carol", "dave", "erin"):
        assert log_in(crowded, name, WRONG).status_code == 401

    wait_s = _refused(log_in(crowded, experimenter.name, experimenter.password))
    assert "from this address" in log_in(crowded, experimenter.name, experimenter.password).text
    assert log_in(_from(app, "10.0.0.2"), experimenter.name, experimenter.password).status_code == 303

    assert wait_s == WINDOW_S
    clock.advance(WINDOW_S / 2)  # well past a second: the address's window is the setting's
    _refused(log_in(crowded, experimenter.name, experimenter.password))
    clock.advance(WINDOW_S / 2 + 0.5)
    assert log_in(crowded, experimenter.name, experimenter.password).status_code == 303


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


@pytest.mark.parametrize(
    "setting", ["login_failures_per_account", "login_failures_per_address", "login_failures_per_server"]
)
def test_the_limits_are_at_least_one(setting):
    with pytest.raises(ValueError, match=setting):
        Settings(**{setting: 0})


def test_attempts_sent_at_once_cannot_pass_the_limit_together():
    """Each attempt is counted before its check: of 40 at once, as many as the limit get through."""
    limiter = LoginLimiter(per_account=5, per_address=1000, per_server=1000, window_s=60)
    start = threading.Barrier(40)

    def attempt(n: int) -> bool:
        start.wait()
        return limiter.attempt("alice", f"10.0.0.{n}") is None

    with ThreadPoolExecutor(max_workers=40) as pool:
        admitted = sum(pool.map(attempt, range(40)))

    assert admitted == 5


def test_past_the_servers_limit_addresses_that_failed_wait_and_clean_ones_are_checked(
    database_url, experimenter, engine, clock
):
    """Failures from many addresses fill the server's limit: then an address that has
    failed is refused (though its own limit has room), while the right password from an
    address without a failure gets in, and a wrong one from such an address is checked."""
    app = _app(database_url, per_account=100, per_address=100, per_server=3)
    attackers = [_from(app, f"192.0.2.{n}") for n in range(1, 4)]
    for n, attacker in enumerate(attackers):
        assert log_in(attacker, f"guess-{n}", WRONG).status_code == 401

    refused = log_in(attackers[0], "guess-again", WRONG)
    wait_s = _refused(refused)
    assert "failed logins on this server" in refused.text
    _refused(log_in(attackers[1], experimenter.name, experimenter.password))  # it failed: it waits too
    assert log_in(_from(app, "198.51.100.7"), experimenter.name, experimenter.password).status_code == 303
    assert log_in(_from(app, "198.51.100.8"), "someone-new", WRONG).status_code == 401
    _refused(log_in(_from(app, "198.51.100.8"), "someone-new", WRONG))  # now it has failed
    assert _audited(engine, "login.failed") == 4

    clock.advance(wait_s + 0.5)
    assert log_in(attackers[0], "guess-again", WRONG).status_code == 401


def test_an_ipv6_address_is_counted_by_its_64(database_url, experimenter):
    app = _app(database_url, per_account=100, per_address=2)
    for host in ("2001:db8:7:1::1", "2001:db8:7:1:ffff:ffff:ffff:fffe"):
        assert log_in(_from(app, host), "carol", WRONG).status_code == 401

    _refused(log_in(_from(app, "2001:db8:7:1::abcd"), experimenter.name, experimenter.password))
    next_network = _from(app, "2001:db8:7:2::1")
    assert log_in(next_network, experimenter.name, experimenter.password).status_code == 303


def test_an_ipv4_address_mapped_into_ipv6_is_counted_as_the_ipv4_address(database_url, experimenter):
    app = _app(database_url, per_account=100, per_address=2)
    assert log_in(_from(app, "203.0.113.5"), "carol", WRONG).status_code == 401
    assert log_in(_from(app, "::ffff:203.0.113.5"), "carol", WRONG).status_code == 401

    _refused(log_in(_from(app, "203.0.113.5"), experimenter.name, experimenter.password))
