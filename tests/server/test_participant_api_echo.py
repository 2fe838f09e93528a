"""No error of the participant's API repeats what was sent (issue 17, item 6): a
recognisable marker in every field of every step kind's body, as the wrong type, as a
long string, as an unknown key, in JSON that does not parse, in the step's key and in
the link; every answer is refused, and none carries the marker. On SQLite only
(tests/databases.py ``ON_SQLITE``)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session

from controllers import SYSTEM_NAMES
from server.settings import Settings
from server.webapp.app import create_app
from server.webapp.routes.participant_api import BODIES
from study.participants.enrolment import create_study
from tests.databases import ON_SQLITE
from tests.lab import LAB_CONTACT
from tests.server.test_participant_api import _at_step, _mapping, short_preset

pytestmark = ON_SQLITE

MARKER = "Zq7MarkerXy"
"""Sent in every field; looked for in every answer."""

STEP_OF_KIND = {
    "welcome": "welcome",
    "consent": "consent",
    "about_you": "about-you",
    "joystick": "joystick",
    "tutorial": "b1-tutorial",
    "tlx": "b1-tlx",
    "likert": "b1-likert",
    "ranking": "ranking",
    "preference": "preference",
    "finish": "finish",
}


@pytest.fixture(params=["ranking", "preference"])
def study(request, engine, database_url, tmp_path) -> tuple[str, str]:
    """A participant's token in a study whose final question is ``request.param``."""
    preset = short_preset(tmp_path).model_copy(update={"final": request.param})
    with Session(engine) as db:
        _, (participant,) = create_study(
            db, preset, 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=4
        )
        return request.param, participant.token


@pytest.fixture
def client(database_url, study) -> Iterator[TestClient]:
    with TestClient(
        create_app(Settings(viewer=False, max_sessions=2, database_url=database_url))
    ) as test_client:
        yield test_client


def _marked(value: Any) -> list[Any]:
    """``value`` with the marker in each way it can be wrong, at every depth of a mapping."""
    ways: list[Any] = [MARKER, MARKER * 200, MARKER + "\n" + MARKER, [MARKER], {MARKER: MARKER}, 10**30]
    if isinstance(value, dict):
        for key, inner in value.items():
            ways += [{**value, key: way} for way in _marked(inner)]
        ways.append({**value, MARKER: MARKER})
    elif isinstance(value, list) and value:
        ways += [[way, *value[1:]] for way in _marked(value[0])]
    return ways


def _fields(kind: str) -> dict[str, Any]:
    """A body of ``kind`` with each field set to a value of its own shape."""
    if kind == "joystick":
        return {"mapping": _mapping()}
    if kind in ("ranking", "preference"):
        return {"order": ["System A", "System B"]} if kind == "ranking" else {"choice": "System A"}
    return {name: None for name in BODIES[kind].model_fields}


def _bodies(kind: str) -> list[Any]:
    fields = _fields(kind)
    bodies = [{**fields, MARKER: 1}, {MARKER: MARKER}, [MARKER], MARKER]
    for name in fields:
        bodies += [{name: way} for way in _marked(fields[name])]
    return bodies


def _refused_without_echo(response, where: str) -> None:
    assert 400 <= response.status_code < 500, f"{where}: {response.status_code} {response.text[:200]}"
    assert MARKER.lower() not in response.text.lower(), (
        f"{where} repeats what was sent: {response.text[:300]}"
    )


def test_no_refused_body_of_any_step_kind_repeats_it(client, engine, study):
    final, token = study
    kinds = [kind for kind in BODIES if kind not in {"ranking", "preference"} - {final}]
    for kind in kinds:
        key = STEP_OF_KIND[kind]
        _at_step(engine, token, key)
        for body in _bodies(kind):
            if body == {"gender": MARKER}:
                continue  # a valid answer: free text, stored as it is
            response = client.post(f"/api/p/{token}/steps/{key}", json=body)
            if response.status_code == 200:  # the marker where any text goes: a key's code
                assert kind == "joystick", body
                assert f'{{"key": "{MARKER}"}}' in json.dumps(body)
                _at_step(engine, token, key)
                continue
            _refused_without_echo(response, f"{kind} {body!r:.80}")


def test_no_refused_request_repeats_it(client, engine, study):
    _, token = study
    _at_step(engine, token, "consent")
    raw = [
        b'{"consent": ' + MARKER.encode() + b"}",
        b'{"' + MARKER.encode() + b'": ',
        MARKER.encode(),
        b'{"consent": "' + MARKER.encode() + b'\xff"}',
    ]
    for content in raw:
        for content_type in ("application/json", "text/plain"):
            response = client.post(
                f"/api/p/{token}/steps/consent", content=content, headers={"content-type": content_type}
            )
            _refused_without_echo(response, f"raw {content!r} as {content_type}")
    for path in (f"/api/p/{token}/steps/{MARKER}", f"/api/p/{token}/steps/{MARKER * 100}"):
        _refused_without_echo(client.post(path, json={}), path[:60])
    for method, path in (
        ("GET", f"/api/p/{MARKER}"),
        ("POST", f"/api/p/{MARKER}/steps/welcome"),
        ("POST", f"/api/p/{MARKER}/trial"),
        ("GET", f"/api/p/{MARKER}/trial"),
        ("POST", f"/api/p/{token}/trial"),  # consent has no trial
        ("GET", f"/api/p/{token}/trial"),  # none runs
    ):
        _refused_without_echo(client.request(method, path, json={MARKER: MARKER}), f"{method} {path}")


def test_the_sandbox_refuses_names_without_repeating_them(client):
    """The sandbox's API and form (on in development) answer an unknown scene or system
    with the valid names, not the one sent."""
    for body in (
        {"scene": MARKER, "system": "png"},
        {"scene": "banana", "system": MARKER},
        {"scene": "banana", "system": "png", "modes": [MARKER]},
        {"scene": "banana", "system": "png", "seed": MARKER},
        {"scene": "banana", "system": "png", MARKER: 1},
    ):
        refused = client.post("/api/sessions", json=body)
        _refused_without_echo(refused, f"POST /api/sessions {body}")
        assert "valid" in refused.text or "should" in refused.text or "not allowed" in refused.text
    for form in ({"scene": MARKER, "system": "png"}, {"scene": "banana", "system": "png", "seed": MARKER}):
        _refused_without_echo(client.post("/sandbox", data=form), f"POST /sandbox {form}")
    assert len(client.app.state.sessions) == 0
