"""A participant's link is theirs alone, and no answer tells which links exist.

docs/security.md: a link "opens that participant's own flow and nothing else: not
another participant's flow". Issue 19: tokens are not enumerable, "the same answer, in
the same time within noise, for a wrong token and a withdrawn one". A link that changes
nothing any more (withdrawn, excluded, withdrawn with the data deleted) is one such: its
answers and their times must be a wrong token's. (A finished participant's link still
shows them their thank-you, as a link of someone who took part must.) SQLite and
PostgreSQL.

They are: study/participants/participant_state.py ``participant_by_link`` answers a
participant who has left as no participant, after the one query on the token that a
wrong token costs too."""

from __future__ import annotations

import json
import secrets
import statistics
import time

import pytest

from study.protocol.questionnaires import TLX_SUBSCALES
from tests.fuzz.conftest import LEFT, OTHER, WALKERS, Lab
from tests.fuzz.fuzzing import assert_clear_refusal
from tests.fuzz.rows import changes, snapshot
from tests.server.sockets import close_of

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

CLOSED = tuple(role for role in LEFT if role != "finished")
"""The links that change nothing any more."""
TIMED_REQUESTS = 100
"""Requests per token, interleaved, for each route timed (a median of 100 varies about
1.4 times as much as one of 200, which the figures below were measured with)."""
TIME_TOLERANCE = 0.30
TIME_FLOOR_S = 0.002
"""Two medians of in-process answer times are "the same within noise" when they differ by
at most 30 % of the larger or 2 ms, whichever is more (issue 19's example). Measured on
the shared 2-core test machine (load average 7 to 20): an answer takes 1 to 5 ms, and the
medians of two wrong tokens, interleaved over 200 rounds, differed by at most 8 %;
interleaving puts both tokens under the same load. 30 % leaves room for a busier
machine, and 2 ms is below the jitter a remote client sees on any network."""


def _routes(token: str, key: str) -> list[tuple[str, str, dict | None]]:
    """Every participant route with ``token``: (method, path, JSON body)."""
    return [
        ("GET", f"/api/p/{token}", None),
        ("POST", f"/api/p/{token}/steps/{key}", {}),
        ("POST", f"/api/p/{token}/trial", None),
        ("GET", f"/api/p/{token}/trial", None),
    ]


def _wrong_token() -> str:
    """A token no participant has, of the shape of a real one (secrets.token_urlsafe(24))."""
    return secrets.token_urlsafe(24)


def _answer(client, method: str, path: str, body: dict | None) -> tuple[int, object]:
    response = client.request(method, path, json=body)
    return response.status_code, response.json()


def test_a_wrong_token_is_refused_in_words_on_every_route(shared_client):
    for method, path, body in _routes(_wrong_token(), "welcome"):
        response = shared_client.request(method, path, json=body)
        assert response.status_code == 404, (method, path)
        assert_clear_refusal(response)


@pytest.mark.parametrize("role", CLOSED)
def test_a_closed_link_is_answered_as_a_wrong_token_is(shared_client, shared_lab: Lab, role):
    client, closed = shared_client, shared_lab.people[role].token
    for (method, path, body), (_, wrong_path, _) in zip(
        _routes(closed, "b1-tlx"), _routes(_wrong_token(), "b1-tlx"), strict=True
    ):
        assert _answer(client, method, path, body) == _answer(client, method, wrong_path, body), path


def _median_times(client, paths: dict[str, str], method: str, body: dict | None) -> dict[str, float]:
    """The median time [s] of TIMED_REQUESTS answers to each of ``paths``, interleaved
    (each round asks every path once, in an order that turns), in process."""
    times: dict[str, list[float]] = {name: [] for name in paths}
    names = list(paths)
    for round_number in range(TIMED_REQUESTS):
        turn = round_number % len(names)
        for name in names[turn:] + names[:turn]:
            start = time.perf_counter()
            client.request(method, paths[name], json=body)
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(taken) for name, taken in times.items()}


@pytest.mark.parametrize(
    ("method", "route", "body"),
    [("GET", "", None), ("POST", "/steps/b1-tlx", {}), ("POST", "/trial", None)],
    ids=["view", "step", "trial"],
)
def test_a_withdrawn_token_takes_a_wrong_tokens_time(shared_client, shared_lab: Lab, method, route, body):
    paths = {
        "wrong": f"/api/p/{_wrong_token()}{route}",
        "withdrawn": f"/api/p/{shared_lab.people['withdrawn'].token}{route}",
    }
    medians = _median_times(shared_client, paths, method, body)
    wrong, withdrawn = medians["wrong"], medians["withdrawn"]
    allowed = max(TIME_TOLERANCE * max(wrong, withdrawn), TIME_FLOOR_S)
    assert abs(wrong - withdrawn) <= allowed, (
        f"medians [ms]: wrong {wrong * 1e3:.2f}, withdrawn {withdrawn * 1e3:.2f}"
    )


def test_a_token_reads_and_changes_only_its_own_participant(client, engine, lab: Lab):
    """Each participant route with A's token (a valid body for A's step, then one for
    every step of the plan) answers with A's code only, and no row of anyone else's
    changes; B's token, code and rows appear in no answer."""
    me, other = lab.people["b1-tlx"], lab.people[OTHER]
    others = [person for role, person in lab.people.items() if role != "b1-tlx"]
    before = snapshot(engine)
    tlx = {subscale.key: 50 for subscale in TLX_SUBSCALES}
    answers = []
    for key in ("b1-tlx", "b1-likert", "b2-tlx", "welcome", "ranking"):
        for method, path, body in _routes(me.token, key):
            answers.append(client.request(method, path, json=tlx if body is not None else None))
    for response in answers:
        text = response.text
        for person in others:
            assert person.token not in text, "another participant's token in an answer"
        if response.status_code == 200 and "code" in response.json():
            assert response.json()["code"] == me.code
    assert other.code not in json.dumps([response.json() for response in answers])
    for change in changes(before, snapshot(engine)):
        owner = change.row.get(
            "participant_id", change.row.get("id") if change.table == "participant" else None
        )
        assert change.table in ("participant", "response", "ranking", "trial", "trial_event", "tick_batch")
        if owner is not None:
            assert owner == me.id, f"{change.table} of participant {owner} changed by {me.code}'s token"


def test_a_participants_token_opens_no_live_session_socket(shared_client, shared_lab: Lab):
    """A session's sockets are addressed by the session's own token: a participant's
    link token there is an unknown session (4404)."""
    token = shared_lab.people[WALKERS[0]].token
    with shared_client.websocket_connect(f"/ws/sessions/{token}/input") as socket:
        assert close_of(socket).code == 4404
