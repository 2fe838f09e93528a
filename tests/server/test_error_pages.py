"""Pages answer errors with a page in words for people; the API keeps JSON."""

import re

import pytest
from fastapi.testclient import TestClient

from server.webapp.app import create_app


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


def test_drive_on_a_full_server_is_a_page_saying_so(client):
    for _ in range(3):  # conftest: room for three
        assert client.post("/api/sessions", json={"scene": "rotation", "system": "png"}).status_code == 201
    response = client.post("/sandbox", data={"scene": "rotation", "system": "png", "seed": "0"})
    assert response.status_code == 503
    assert _is_page(response)
    assert "All 3 live sessions this server runs are in use" in response.text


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
