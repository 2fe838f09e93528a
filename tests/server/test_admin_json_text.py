"""Every admin route that takes a JSON body refuses a string with a lone surrogate
(U+D800-U+DFFF unpaired: the escape ``\\ud800``, a key's or a value's, nested or not)
with a 422 that says where and why, and nothing in the database changes; the route
table here covers every state-changing /api/admin route, so a new one is tested or
fails the test. A pair of escapes (an emoji) is one character and is taken. SQLite
and PostgreSQL."""

from __future__ import annotations

import json
from typing import Any

from fastapi.routing import iter_route_contexts
from sqlmodel import Session, select

from study.participants.consent_contact import set_contact
from study.participants.enrolment import create_study
from study.participants.study_settings import TASK_ORDERS
from study.storage.tables import Trial
from tests.fuzz.rows import Snapshot, snapshot
from tests.lab import LAB_CONTACT
from tests.server.admin import csrf_of
from tests.study.test_management import ACTOR, participants_of
from tests.study.test_progress import SHORT, SYSTEMS, walk_to

PARTICIPANT = "/api/admin/studies/{study_id}/participants/{code}"
LONE = "\ud800"
"""A lone high surrogate: json.dumps writes it as the escape ``\\ud800``."""

BODIES: dict[str, tuple[dict[str, Any], list[tuple[str, ...]]]] = {
    "/api/admin/studies/{study_id}/contact": ({"contact": LAB_CONTACT}, [("contact",)]),
    "/api/admin/studies/{study_id}/participants": ({"count": 1}, []),
    "/api/admin/studies/{study_id}/settings": ({"task_order": TASK_ORDERS[0]}, [("task_order",)]),
    f"{PARTICIPANT}/input-settings": ({"dead_zone": 0.1, "speed_scale": 1.0, "mapping": {}}, []),
    f"{PARTICIPANT}/withdraw": ({"reason": "asked to stop"}, [("reason",)]),
    f"{PARTICIPANT}/exclude": ({"reason": "did not follow the task"}, [("reason",)]),
    f"{PARTICIPANT}/notes": ({"text": "came late"}, [("text",)]),
    "/api/admin/trials/{trial_id}/invalidate": ({"reason": "a fault in the arm"}, [("reason",)]),
    "/api/admin/playbacks/{token}/control": ({"action": "seek", "t_s": 1.0}, [("action",)]),
}
"""Each route's body: a valid one, and the paths of its text fields."""
WITHOUT_BODY = {"/api/admin/studies/{study_id}/close", "/api/admin/trials/{trial_id}/playback"}
"""State-changing routes that read no body (a DELETE of a playback is not a POST)."""


def _with(body: dict[str, Any], path: tuple[str, ...], text: str) -> dict[str, Any]:
    changed = json.loads(json.dumps(body))
    *parents, last = path
    place = changed
    for key in parents:
        place = place[key]
    place[last] = text
    return changed


def _cases() -> list[tuple[str, dict[str, Any], str]]:
    """(route, body, where the detail says the surrogate is): each text field with a
    lone surrogate in the middle, and each body and its inner objects with a key that
    has one."""
    cases = []
    for route, (body, fields) in BODIES.items():
        for path in fields:
            cases.append((route, _with(body, path, f"Dr A{LONE}b"), "body." + ".".join(path)))
        cases.append((route, {**body, f"x{LONE}": 1}, "body"))
        for key, value in body.items():
            if isinstance(value, dict):
                cases.append((route, {**body, key: {**value, LONE: 1}}, f"body.{key}"))
    return cases


def _everything(engine) -> Snapshot:
    """Every table's rows (an instance's heartbeat left out: tests/fuzz/rows.py), but the
    logins' (a request refreshes its login's last use)."""
    return {table: rows for table, rows in snapshot(engine).items() if table != "admin_session"}


def test_every_admin_json_field_refuses_a_lone_surrogate_and_changes_nothing(admin_client, engine):
    state_changing = {
        context.path
        for context in iter_route_contexts(admin_client.app.routes)
        if context.path.startswith("/api/admin/")
        and set(getattr(context, "methods", ())) & {"POST", "PUT", "PATCH"}
    }
    assert state_changing == set(BODIES) | WITHOUT_BODY
    with Session(engine) as session:
        study, _ = create_study(session, SHORT, 2, known_systems=SYSTEMS, seed=3)
        set_contact(session, study, LAB_CONTACT, actor=ACTOR)
        first, _ = participants_of(session, study)
        walk_to(session, first, "b1-trial-1")
        (done,) = session.exec(select(Trial).where(Trial.step_key == "b1-practice-1")).all()
        names = {"study_id": study.id, "code": first.code, "trial_id": done.id, "token": "a-playback"}
    before = _everything(engine)
    headers = {"X-CSRF-Token": csrf_of(admin_client), "content-type": "application/json"}

    for route, body, where in _cases():
        url = route.format(**names)
        response = admin_client.post(url, content=json.dumps(body), headers=headers)
        assert response.status_code == 422, (url, body, response.text)
        detail = response.json()["detail"]
        assert detail.startswith(f"{where}: has a lone surrogate"), (url, detail)
        assert "Unicode text" in detail  # what is taken

    assert _everything(engine) == before
    emoji = {"text": "came late \ud83e\udd16"}  # one character, U+1F916, as a pair of escapes
    url = f"{PARTICIPANT}/notes".format(**names)
    assert admin_client.post(url, content=json.dumps(emoji), headers=headers).status_code == 201
