"""A flood of logins from many addresses: passwords are checked in turn, never more at
once than login_checks_at_once; logins beyond the line are answered 503 at once, with
when to try again, unchecked; and the right password from an address that has not failed
gets in while the flood's failures hold the server's limit.

The checks are counted by wrapping the login route's ``authenticate`` (the one argon2
verification of a login); each wrapped check lasts long enough that logins sent
together overlap. Nothing here is timed."""

from __future__ import annotations

import re
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from fastapi.testclient import TestClient

from server.settings import Settings
from server.webapp.app import create_app
from server.webapp.routes.admin import login as login_routes
from server.webapp.security.password_checks import BusyError, PasswordCheckLine
from tests.server.admin import login_form_token

WRONG = "certainly not the password"
CHECK_S = 0.05
"""How long each instrumented check lasts [s]: long beside a request's own way through
the test client, so that logins sent together are in the line together."""


class CountedChecks:
    """``authenticate`` as the login route calls it, counting the checks running at once."""

    def __init__(self, real) -> None:
        self._real = real
        self._lock = threading.Lock()
        self.running = 0
        self.most_at_once = 0
        self.names: list[str] = []

    def __call__(self, session, name, password):
        with self._lock:
            self.running += 1
            self.most_at_once = max(self.most_at_once, self.running)
            self.names.append(name)
        try:
            time.sleep(CHECK_S)
            return self._real(session, name, password)
        finally:
            with self._lock:
                self.running -= 1


@pytest.fixture
def checks(monkeypatch) -> CountedChecks:
    counted = CountedChecks(login_routes.authenticate)
    monkeypatch.setattr(login_routes, "authenticate", counted)
    return counted


def _app(database_url, **login):
    return create_app(Settings(viewer=False, database_url=database_url, **login))


class Browser:
    """A client at one address with the login form loaded (its cookie and token)."""

    def __init__(self, app, address: str) -> None:
        self.client = TestClient(app, client=(address, 50000))
        self.token = login_form_token(self.client)

    def log_in(self, name: str, password: str):
        form = {"name": name, "password": password, "csrf_token": self.token, "next": ""}
        return self.client.post("/admin/login", data=form, follow_redirects=False)


def _all_at_once(browsers: list[Browser], name_of, password: str) -> list:
    start = threading.Barrier(len(browsers))

    def send(n: int):
        start.wait()
        return browsers[n].log_in(name_of(n), password)

    with ThreadPoolExecutor(max_workers=len(browsers)) as pool:
        return list(pool.map(send, range(len(browsers))))


@pytest.mark.parametrize("at_once", [1, 2])
def test_logins_sent_at_once_are_checked_in_turn_and_the_rest_are_told_the_server_is_busy(
    database_url, checks, at_once
):
    waiting = 3
    app = _app(
        database_url,
        login_checks_at_once=at_once,
        login_checks_waiting=waiting,
        login_check_wait_s=30.0,
        login_failures_per_server=1000,
    )
    browsers = [Browser(app, f"192.0.2.{n}") for n in range(1, 25)]

    answers = _all_at_once(browsers, lambda n: f"guess-{n}", WRONG)

    codes = [answer.status_code for answer in answers]
    assert set(codes) <= {401, 503}, codes
    assert checks.most_at_once == at_once  # overlapping logins, and never more checks at once
    assert codes.count(401) == len(checks.names) >= at_once + waiting
    busy = [answer for answer in answers if answer.status_code == 503]
    assert busy, "24 logins at once, with room for 5 at most: some are refused"
    for answer in busy:
        wait_s = int(answer.headers["Retry-After"])
        assert 1 <= wait_s <= 30
        assert re.search(rf"busy checking other logins.*try again in {wait_s} seconds", answer.text)


def test_a_login_that_waits_too_long_for_its_turn_is_answered_busy(database_url, checks, experimenter):
    app = _app(database_url, login_checks_at_once=1, login_checks_waiting=1, login_check_wait_s=0.01)
    first, second = Browser(app, "192.0.2.1"), Browser(app, "192.0.2.2")

    answers = _all_at_once([first, second], lambda n: experimenter.name, experimenter.password)

    assert sorted(a.status_code for a in answers) == [303, 503]  # the second waited 0.01 s of 0.05
    assert len(checks.names) == 1


def test_the_right_password_from_a_clean_address_gets_in_during_a_flood(database_url, checks, experimenter):
    """12 addresses fail, filling the server's limit of 3; while all 12 keep sending
    logins, none of theirs is checked, and the experimenter's own is."""
    app = _app(database_url, login_checks_at_once=1, login_checks_waiting=2, login_failures_per_server=3)
    flood = [Browser(app, f"192.0.2.{n}") for n in range(1, 13)]
    for n, browser in enumerate(flood):
        assert browser.log_in(f"guess-{n}", WRONG).status_code == 401
    checked_before = len(checks.names)
    experimenter_browser = Browser(app, "198.51.100.20")
    flooding = threading.Event()
    answers: list[int] = []

    def keep_flooding(browser: Browser) -> None:
        while not flooding.is_set():
            answers.append(browser.log_in("guess-again", WRONG).status_code)

    with ThreadPoolExecutor(max_workers=len(flood)) as pool:
        for browser in flood:
            pool.submit(keep_flooding, browser)
        while len(answers) < 2 * len(flood):
            time.sleep(0.01)
        experimenters = experimenter_browser.log_in(experimenter.name, experimenter.password)
        flooding.set()

    assert experimenters.status_code == 303
    assert set(answers) == {429}
    assert checks.names[checked_before:] == [experimenter.name]


def test_the_line_gives_a_place_back_whatever_happens_in_it():
    line = PasswordCheckLine(at_once=1, waiting=0, wait_s=0.01)

    def failing_check() -> None:
        with line.place() as turn:
            turn.wait()
            raise RuntimeError("the check failed")

    with pytest.raises(RuntimeError):
        failing_check()
    with line.place() as turn:
        turn.wait()  # the turn came back
        with pytest.raises(BusyError), line.place():
            pass  # the only place is taken
