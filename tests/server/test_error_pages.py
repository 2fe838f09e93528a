"""Pages answer errors with a page in words for people; the API keeps JSON."""

import re

import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient

from server.settings import Settings
from server.webapp.app import create_app
from server.webapp.deps import SANDBOX_OFF
from server.webapp.error_pages import DATABASE_AWAY, SERVER_FAULT


def _is_page(response):
    return response.headers["content-type"].startswith("text/html") and "<h1>" in response.text


def test_a_page_of_no_session_is_a_page_not_json(client):
    response = client.get("/live/nope")
    assert response.status_code == 404
    assert _is_page(response)
    assert "There is no such session" in response.text
    assert "detail" not in response.text


def test_the_page_of_an_ended_session_says_how_it_ended(client, session):
    client.delete(f"/api/sessions/{session['token']}")
    response = client.get(f"/live/{session['token']}")
    assert response.status_code == 410
    assert _is_page(response)
    assert "This session has ended" in response.text
    assert "This session was closed." in response.text


def test_drive_on_a_full_sandbox_is_a_page_saying_so(client):
    for _ in range(2):  # conftest: room for two in the sandbox
        assert client.post("/api/sessions", json={"scene": "rotation", "system": "png"}).status_code == 201
    response = client.post("/sandbox", data={"scene": "rotation", "system": "png", "seed": "0"})
    assert response.status_code == 503
    assert _is_page(response)
    assert "All 2 places for trying the robot out are in use" in response.text


@pytest.mark.parametrize("path", ["/no/such/page", "/live/"])
def test_an_unknown_address_is_a_page(client, path):
    response = client.get(path)
    assert response.status_code == 404
    assert _is_page(response)
    assert "There is no page at this address." in response.text


def test_a_bad_form_is_a_short_page(client):
    response = client.post("/sandbox", data={"scene": "rotation", "system": "png", "seed": "-1" * 500})
    assert response.status_code == 422
    assert _is_page(response)
    assert "-1-1" not in response.text, "the input is not echoed"


def test_the_api_keeps_json(client):
    response = client.get("/api/sessions/nope/state")
    assert response.status_code == 404
    assert response.json() == {
        "detail": "There is no such session: the link may be wrong, or the session ended long ago."
    }


def test_a_fault_of_the_server_is_a_page_in_words(settings):
    app = create_app(settings)

    @app.get("/broken")
    def broken() -> None:
        raise RuntimeError("a bug")

    with TestClient(app, raise_server_exceptions=False) as client:
        response = client.get("/broken")
    assert response.status_code == 500
    assert _is_page(response)
    assert "Something went wrong on the server." in response.text
    assert "a bug" not in response.text


def _blind_participant_page(response):
    """The participant's layout, and nothing that names a system, the app or the sandbox."""
    text = response.text
    assert _is_page(response)
    assert "Robot arm study" in text
    assert not re.search(r"\b(png|cartesian|scl)\b|Point and Go|pointandgo", text)
    assert 'href="/"' not in text, "no way to the sandbox"


@pytest.mark.parametrize("path", ["/p/", "/p/some-token/no-such-page"])
def test_an_unknown_address_under_a_participants_link_is_the_participants_page(client, path):
    """Walk finding 1: the sandbox's error page named the app (whose system is Point
    and Go) and led to the sandbox, which lists every system by its name."""
    response = client.get(path)
    assert response.status_code == 404
    _blind_participant_page(response)
    assert "ask the experimenter" in response.text


def test_a_fault_under_a_participants_link_is_the_participants_page(settings):
    app = create_app(settings)

    @app.get("/p/{token}/broken")
    def broken(token: str) -> None:
        raise RuntimeError("a bug in png")

    with TestClient(app, raise_server_exceptions=False) as client:
        response = client.get("/p/some-token/broken")
    assert response.status_code == 500
    _blind_participant_page(response)
    assert "Something went wrong on the server." in response.text


SANDBOX_CHROME = re.compile(r"pointandgo|Point and Go|<header|<a ")
"""The sandbox's header, its name (whose tagline names a system) or a link."""


def test_with_the_sandbox_off_the_start_page_and_every_other_page_are_neutral():
    """Issue 18: a participant who opens the server's root (or a wrong address) meets
    no sandbox: no header, no app name, no link."""
    with TestClient(create_app(Settings(viewer=False, sandbox=False))) as client:
        for path, words in (("/", SANDBOX_OFF), ("/no/such/page", "There is no page at this address.")):
            response = client.get(path)
            assert response.status_code == 404
            assert _is_page(response)
            assert words in response.text
            assert not SANDBOX_CHROME.search(response.text), (path, SANDBOX_CHROME.search(response.text))


def test_a_3d_views_pane_is_neutral_when_its_session_has_gone(client, session):
    """The pane a study trial's page shows: its session gone, the page in it says so
    without the sandbox's header, name or links (issue 18), even with the sandbox on."""
    client.delete(f"/api/sessions/{session['token']}")
    for token, code, words in ((session["token"], 410, "This session was closed."), ("nope", 404, "no such")):
        response = client.get(f"/viewer/{token}/")
        assert response.status_code == code
        assert _is_page(response)
        assert words in response.text
        assert not SANDBOX_CHROME.search(response.text), SANDBOX_CHROME.search(response.text)


def _failing(error):
    def fail(*_args, **_kwargs):
        raise error

    return fail


@pytest.mark.parametrize(
    "driver_error",
    [
        "connection to server at 127.0.0.1, port 5432 failed: Connection refused",
        "database is locked",
    ],
)
def test_a_database_that_does_not_answer_is_a_503_to_try_again(settings, monkeypatch, caplog, driver_error):
    from study.participants import progress

    error = sa.exc.OperationalError("SELECT participant", {"token": "secret-token"}, Exception(driver_error))
    monkeypatch.setattr(progress, "participant_by_link", _failing(error))
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        answer = client.get("/api/p/secret-token")
        page = client.get("/p/secret-token")
    assert (answer.status_code, answer.json()) == (503, {"detail": DATABASE_AWAY})
    assert answer.headers["retry-after"].isdigit()
    assert page.status_code == 503
    assert _is_page(page)
    assert "Please try again in a moment." in page.text
    logged = "\n".join(record.getMessage() for record in caplog.records)
    assert "the database is not answering" in logged
    assert "secret-token" not in logged, "neither the address nor the statement's parameters are logged"
    assert "Traceback" not in caplog.text


def test_a_database_that_refuses_the_statement_is_a_500_with_its_traceback(settings, monkeypatch):
    """A statement refused (here: no such table) is the server's fault, not an outage:
    the 500 page in words, the error raised on to the server (which logs its traceback)."""
    from study.participants import progress

    error = sa.exc.OperationalError("SELECT participant", {}, Exception("no such table: participant"))
    monkeypatch.setattr(progress, "participant_by_link", _failing(error))
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        answer = client.get("/api/p/some-token")
    assert (answer.status_code, answer.json()) == (500, {"detail": SERVER_FAULT})
    with TestClient(create_app(settings)) as client, pytest.raises(sa.exc.OperationalError):
        client.get("/api/p/some-token")
