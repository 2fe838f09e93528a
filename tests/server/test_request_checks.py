"""What the API refuses, and how: strictly typed bodies, a short 422 that never
echoes the input (not even NaN, which JSON cannot carry back), bodies capped with a
413, and no sessions at all when the sandbox is off."""

import json

import pytest
from fastapi.testclient import TestClient

from server.settings import Settings
from server.webapp.app import create_app

CREATE = {"scene": "rotation", "system": "png"}


def _post(client, url, text):
    return client.post(url, content=text, headers={"content-type": "application/json"})


@pytest.mark.parametrize(
    "body",
    [
        '{"scene": "rotation", "system": "png", "seed": NaN}',
        '{"scene": "rotation", "system": "png", "seed": Infinity}',
        '{"scene": "rotation", "system": "png", "seed": "7"}',
        '{"scene": "rotation", "system": "png", "seed": 1.0}',
        '{"scene": "rotation", "system": "png", "seed": true}',
        '{"scene": 5, "system": "png"}',
        '{"scene": "rotation", "system": "png", "modes": ["translation", 1]}',
    ],
)
def test_a_create_body_of_the_wrong_types_is_refused_briefly(client, body):
    response = _post(client, "/api/sessions", body)
    assert response.status_code == 422
    detail = response.json()["detail"]
    assert detail.startswith("body.")
    assert len(detail) < 200
    assert "NaN" not in detail
    assert "Infinity" not in detail
    assert len(client.app.state.sessions) == 0


@pytest.mark.parametrize(
    "body",
    ['{"seed": NaN}', '{"seed": "7"}', '{"seed": 2.0}', '{"seed": false}', '{"noise": "no"}', '{"noise": 0}'],
)
def test_a_reset_body_of_the_wrong_types_is_refused_briefly(client, session, body):
    response = _post(client, f"/api/sessions/{session['token']}/reset", body)
    assert response.status_code == 422
    assert response.json()["detail"].startswith("body.")


def test_a_body_of_many_errors_is_answered_in_a_few_words(client):
    body = {"scene": "rotation", "system": "png", **{f"field{i}": "x" * 1000 for i in range(1000)}}
    response = client.post("/api/sessions", json=body)
    assert response.status_code in (413, 422)
    assert len(response.content) < 300


def test_a_large_body_is_refused_with_413_without_being_echoed(client):
    body = json.dumps({**CREATE, "pad": "x" * 10_000_000})
    response = _post(client, "/api/sessions", body)
    assert response.status_code == 413
    assert response.json()["detail"] == "The request is larger than the 16384 bytes this server takes."


def test_a_large_body_without_a_length_is_refused_too(client):
    def chunks():  # sent chunked: the request does not say its length
        yield b'{"scene": "rotation", "system": "png", "pad": "'
        for _ in range(100):
            yield b"x" * 1000
        yield b'"}'

    response = client.post("/api/sessions", content=chunks(), headers={"content-type": "application/json"})
    assert response.status_code == 413
    assert len(client.app.state.sessions) == 0


def test_without_the_sandbox_nobody_starts_a_session():
    with TestClient(create_app(Settings(viewer=False, sandbox=False))) as client:
        response = client.post("/api/sessions", json=CREATE)
        assert response.status_code == 403
        assert "sessions here are started by a study" in response.json()["detail"]
        assert len(client.app.state.sessions) == 0


def test_the_sandbox_setting_is_read_from_the_environment(monkeypatch):
    monkeypatch.setenv("POINTANDGO_SANDBOX", "false")
    assert Settings().sandbox is False
