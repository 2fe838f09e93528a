"""Ids in admin addresses beyond what a database holds: every admin route with an id
(enumerated from the app, as tests/server/test_admin_access.py does) answers a logged-in
experimenter in words (404 or 422, saying what is valid), never 500: for 2**31 (one past
PostgreSQL's INTEGER, the id columns' type), 2**63 (one past SQLite's) and 2**64; and
finds nothing, in words, at 2**31 - 1, the largest id it takes."""

from __future__ import annotations

import re

import pytest
from starlette.websockets import WebSocketDisconnect

from server.webapp.routes.admin.ids import MAX_ID
from tests.server.admin import admin_post, csrf_of
from tests.server.test_admin_access import _guarded_routes

ID_PARAMETER = re.compile(r"\{(\w+_id)\}")
TOO_LARGE = (2**31, 2**63, 2**64)


def _routes_with_ids(app):
    found = [(path, kind, route) for path, kind, route in _guarded_routes(app) if ID_PARAMETER.search(path)]
    assert len(found) >= 20, found  # studies, participants, trials, spectating, replay, export, results
    return found


def _filled(path: str, value: int) -> str:
    return ID_PARAMETER.sub(str(value), path).replace("{code}", "P01").replace("{figure}", "likert")


def _close_code(client, url: str, headers: dict[str, str]) -> int:
    """The code a websocket is closed with, before or after it is accepted."""
    try:
        with client.websocket_connect(url, headers=headers) as socket:
            for _ in range(100):  # what a viewer is sent first, if anything, then the close
                socket.receive_bytes()
    except WebSocketDisconnect as closed:
        return closed.code
    raise AssertionError(f"{url} was not closed")


@pytest.mark.parametrize("value", [*TOO_LARGE, MAX_ID])
def test_every_admin_route_with_an_id_answers_in_words_whatever_the_id(admin_client, value):
    answered = []
    for path, kind, route in _routes_with_ids(admin_client.app):
        url = re.sub(r"\{(\w+)(?::\w+)?\}", "svg", _filled(path, value))
        if kind == "websocket":
            headers = {"Origin": "http://testserver", "X-CSRF-Token": csrf_of(admin_client)}
            assert _close_code(admin_client, url, headers) != 1011, url  # 1011: the server's own error
            answered.append(url)
            continue
        for method in sorted(route.methods - {"HEAD"}):
            if method == "GET":
                response = admin_client.get(url, follow_redirects=False)
            else:
                response = admin_post(admin_client, url, json={})
            assert response.status_code in (404, 422), (method, url, response.status_code, response.text)
            if value > MAX_ID:
                assert str(MAX_ID) in response.text, (method, url, response.text)  # what would be valid
                if not url.startswith("/api/"):
                    assert "Please check the address" in response.text, url
            else:
                assert "Something went wrong" not in response.text
            answered.append(f"{method} {url}")
    assert answered


def test_the_audit_logs_study_filter_takes_no_id_beyond_64_bits(admin_client):
    for value in (*(str(v) for v in TOO_LARGE), "²"):
        for url in ("/admin/audit", "/api/admin/audit"):
            response = admin_client.get(url, params={"study": value})
            assert response.status_code == 422, (url, value, response.text)
            assert str(MAX_ID) in response.text
