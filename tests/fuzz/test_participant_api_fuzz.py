"""The participant's API (/api/p/{token}) fuzzed from the OpenAPI document, with a real
participant's token in the path: schemathesis's cases (valid by the schema and not),
the step's key drawn from the participant's plan or anything, and the body drawn from
the documented examples, the examples with a field set to any JSON value (NaN and the
infinities included), any JSON, deep nesting, or bytes that are not JSON.

What the API promises (server/webapp/routes/participant_api.py): no 5xx; 404 for a link
that is not valid, 409 for a step out of turn, 422 in one line for a body that cannot be
used, none of which changes anything; every code and success body as the document says.
Afterwards the rows say what the fuzz stored: only what a valid request of the
participant's own could (their answers, by the study's own validators; their steps
forward; their trials), and nothing of anyone else's (docs/security.md: a link "opens
that participant's own flow and nothing else")."""

from __future__ import annotations

import json

from hypothesis import given
from hypothesis import strategies as st
from sqlmodel import Session

from server.webapp.routes.participant_api import BODY_EXAMPLES, InputMapping
from study.participants.progress import participant_plan
from study.protocol.flow import Step
from study.protocol.questionnaires import (
    validate_demographics,
    validate_likert,
    validate_preference,
    validate_ranking,
    validate_tlx,
)
from study.storage.tables import Participant
from tests.fuzz.conftest import WALKERS, Lab
from tests.fuzz.fuzzing import (
    api_schema,
    assert_quiet_log,
    cases,
    check_answer,
    fuzz_settings,
    operations,
    raw_bodies,
    send,
)
from tests.fuzz.rows import Change, Snapshot, changes, snapshot

PARTICIPANT_API = r"^/api/p/"
OPERATIONS = {
    "GET /api/p/{token}",
    "POST /api/p/{token}/steps/{key}",
    "POST /api/p/{token}/trial",
    "GET /api/p/{token}/trial",
}
EXAMPLES_PER_PARTICIPANT = 50
"""Cases per fuzzed participant (eight, one at each step of WALKERS): the 400 took 2.6 s
(SQLite) and 3.9 s (PostgreSQL) on the shared 2-core test machine."""
VALID_BODIES = [example["value"] for example in BODY_EXAMPLES.values()]
"""The API's own examples: a valid body of each kind, so that the fuzz also moves on."""

OWN_COLUMNS = {
    *("step", "status", "consented_at", "last_seen_at", "finished_at"),
    *("age", "gender", "handedness", "robot_experience", "joystick_experience"),
    *("mapping", "dead_zone"),
}
"""What a participant's own requests may change of their row."""
ABOUT_YOU = ("age", "gender", "handedness", "robot_experience", "joystick_experience")
INSTRUMENTS = {"about_you": "demographics", "tlx": "tlx", "likert": "likert"}


def test_the_participant_api_refuses_bad_input_in_words_and_stores_only_valid_answers(
    client, engine, lab: Lab, caplog, capfd
):
    schema = api_schema(client, PARTICIPANT_API)
    found = operations(schema)
    assert {operation.label for operation in found} == OPERATIONS
    for role in WALKERS:
        person = lab.people[role]
        with Session(engine) as session:
            steps = participant_plan(session, session.get_one(Participant, person.id))
        before = snapshot(engine)
        _fuzz(client, found, person.token, steps, role)
        # A trial the fuzz started ends here, its last ticks stored: the next
        # participant's rows are theirs alone.
        client.app.state.trials.abandon(person.token)
        assert client.app.state.recorder.flush()
        after = snapshot(engine)
        _assert_only_own_valid_rows(list(changes(before, after)), before, after, person.id, steps)
    assert_quiet_log(caplog, capfd)


def _fuzz(client, found, token: str, steps: list[Step], current: str) -> None:
    """``EXAMPLES_PER_PARTICIPANT`` cases with ``token``; a step's key is often the current
    step's, and its body often a valid one of that step's kind, so that the fuzz gets past
    the turn check and also moves the participant on."""
    strategy = st.one_of([cases(operation, {"token": token}) for operation in found])
    kind = _step(steps, current).kind
    valid_now = json.dumps(BODY_EXAMPLES.get(kind, BODY_EXAMPLES["acknowledge"])["value"]).encode()
    keys = st.sampled_from([None, current, current, *[step.key for step in steps]])
    contents = st.none() | st.just(valid_now) | raw_bodies(VALID_BODIES)

    @fuzz_settings(EXAMPLES_PER_PARTICIPANT)
    @given(case=strategy, key=keys, content=contents)
    def one_case(case, key, content):
        if case.operation.label == "POST /api/p/{token}/steps/{key}":
            path = case.formatted_path if key is None else f"/api/p/{token}/steps/{key}"
            response = send(client, case, path=path, content=content)
        else:
            response = send(client, case)
        check_answer(case, response)

    one_case()


def _assert_only_own_valid_rows(
    found: list[Change], before: Snapshot, after: Snapshot, participant_id: int, steps: list[Step]
) -> None:
    """Each change is one a valid request of the participant's could make."""
    now = after["participant"][(participant_id,)]
    trials = {key[0] for key, row in after["trial"].items() if row["participant_id"] == participant_id}
    for change in found:
        assert change.after is not None, f"a {change.table} row went: {change.before}"
        if change.table == "participant":
            assert change.row["id"] == participant_id, f"another participant changed: {change.columns}"
            _assert_own_row(change, steps)
        elif change.table in ("response", "ranking"):
            assert change.before is None, f"a stored {change.table} changed: {change.columns}"
            assert change.row["participant_id"] == participant_id, f"another's {change.table} stored"
            _assert_valid_answer(change, steps, now)
        elif change.table == "trial":
            assert change.row["participant_id"] == participant_id, "another's trial changed"
            step = _step(steps, change.row["step_key"])
            assert step.kind in ("tutorial", "trial"), step
            assert steps.index(step) <= now["step"], "a trial of a step not reached"
        elif change.table in ("trial_event", "tick_batch"):
            assert change.row["trial_id"] in trials, f"a {change.table} row of another's trial"
        else:
            raise AssertionError(f"a participant's request changed {change.table}: {change.after}")
    assert set(before) == set(after)


def _assert_own_row(change: Change, steps: list[Step]) -> None:
    assert change.before is not None
    old, new = change.before, change.row
    assert change.columns <= OWN_COLUMNS, change.columns - OWN_COLUMNS
    assert new["step"] >= old["step"], "a step went back"
    finished = steps[new["step"]].kind == "finish"
    assert new["status"] == ("finished" if finished else "active" if new["step"] > 0 else "enrolled")
    assert (new["finished_at"] is not None) == finished
    if "consented_at" in change.columns:
        assert old["consented_at"] is None
        assert new["step"] > _index(steps, "consent")
    changed_about = {name: new[name] for name in ABOUT_YOU if name in change.columns}
    if changed_about:
        assert new["step"] > _index(steps, "about-you")
        assert {
            name: value
            for name, value in validate_demographics(changed_about).items()
            if name in changed_about
        } == changed_about
    if change.columns & {"mapping", "dead_zone"}:
        assert new["step"] > _index(steps, "joystick")
        if new["mapping"] is None:
            assert new["dead_zone"] == old["dead_zone"], "no mapping: the dead zone stays"
        else:
            mapping = InputMapping.model_validate_json(json.dumps(new["mapping"]))
            assert new["dead_zone"] == mapping.dead_zone


def _assert_valid_answer(change: Change, steps: list[Step], now: dict) -> None:
    row = change.row
    step = _step(steps, row["step_key"])
    assert steps.index(step) < now["step"], "an answer stored for a step not done"
    if change.table == "response":
        assert row["instrument"] == INSTRUMENTS[step.kind]
        validate = {"about_you": validate_demographics, "tlx": validate_tlx, "likert": validate_likert}
        assert validate[step.kind](row["answers"]) == row["answers"]
        assert row["system"] == step.system
        return
    assert row["kind"] == step.kind
    systems = now["system_order"]
    if step.kind == "ranking":
        assert validate_ranking(row["systems"], systems) == row["systems"]
    else:
        (choice,) = row["systems"]
        assert validate_preference(choice, systems) == choice


def _step(steps: list[Step], key: str) -> Step:
    (step,) = [step for step in steps if step.key == key]
    return step


def _index(steps: list[Step], key: str) -> int:
    return steps.index(_step(steps, key))
