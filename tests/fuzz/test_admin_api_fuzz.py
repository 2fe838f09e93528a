"""The experimenters' JSON API (/api/admin/...) fuzzed from the OpenAPI document, logged
in and with the login's CSRF token: schemathesis's cases (valid by the schema and not),
their path parameters either drawn or a real study's, participant's and trial's (so the
fuzz gets past the look-ups), their bodies schemathesis's, a valid one, or a valid one
with a field set to any JSON value (NaN and the infinities included), deep nesting or
bytes that are not JSON.

What the API promises: no 5xx, a refusal in one line (``{"detail"}``), and every change
an experimenter makes is in the audit log with the change, in the same transaction, or
neither is (docs/security.md, "The audit log cannot be edited"). So afterwards each row
changed is explained by an entry of this login's experimenter, each entry by its change;
no account was made, no row went, and nothing of the participants' own (answers, ticks)
changed."""

from __future__ import annotations

import json
import re
from collections import Counter
from typing import Any

from hypothesis import given
from hypothesis import strategies as st
from sqlmodel import Session, select

from study.participants.enrolment import create_study
from study.storage.tables import Trial
from tests.fuzz.conftest import ACTOR, OTHER, Lab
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
from tests.fuzz.rows import Change, changes, snapshot
from tests.server.admin import csrf_of
from tests.server.test_admin_json_text import BODIES
from tests.study.test_progress import SHORT, SYSTEMS

ADMIN_API = r"^/api/admin/"
EXAMPLES = 300
"""Cases in all, over the API's operations: 3.3 s (SQLite) and 2.2 s (PostgreSQL) on the
shared 2-core test machine."""

AUDITED = {
    ("study", "settings"): "study.settings",
    ("study", "contact"): "study.contact",
    ("study", "closed_at"): "study.close",
    ("study", "next_slot"): "participant.add",
    ("participant", "status"): ("participant.withdraw", "participant.exclude"),
    ("participant", "dead_zone"): "participant.input_settings",
    ("participant", "speed_scale"): "participant.input_settings",
    ("participant", "mapping"): "participant.input_settings",
    ("participant", "redo_steps"): "trial.invalidate",
    ("participant", "task_order"): "study.settings",
    ("trial", "outcome"): "trial.invalidate",
    ("trial", "outcome_reason"): "trial.invalidate",
    ("trial", "ended_at"): "trial.invalidate",
}
"""(table, column) -> the audit action that changes it through the JSON API (a study's
new task order re-orders its participants' tasks: study.participants.study_settings; an
enrolment moves the study's Latin-square counter on)."""
ADDED = {"participant": "participant.add", "participant_note": "participant.note"}
"""Rows the API adds, each with an entry of its own."""
PATH_PARAMETER = re.compile(r"\{(\w+)\}")


def test_the_admin_api_refuses_bad_input_in_words_and_audits_every_change(
    admin_client, engine, lab: Lab, caplog, capfd
):
    with Session(engine) as session:  # a study nobody has started: its settings can change
        fresh, _ = create_study(session, SHORT, 2, known_systems=SYSTEMS, seed=5, actor=ACTOR)
        other_trial = session.exec(
            select(Trial).where(Trial.participant_id == lab.people[OTHER].id, Trial.step_key == "b1-trial-1")
        ).one()
        fresh_id, trial_id = fresh.id, other_trial.id
    fixed = [
        {"study_id": study_id, "code": lab.people[role].code, "trial_id": trial_id}
        for study_id in (lab.study_id, fresh_id)
        for role in (OTHER, "b1-tlx", "withdrawn")
    ] + [{"study_id": fresh_id, "code": "P01", "participant_id": lab.people[OTHER].id}]
    found = operations(api_schema(admin_client, ADMIN_API))
    assert len(found) >= 15, [operation.label for operation in found]
    before = snapshot(engine)

    strategy = st.one_of(
        [
            cases(operation, names)
            for operation in found
            for names in _variants(operation.path, fixed)
            if not (operation.path.endswith("/close") and names and names["study_id"] == lab.study_id)
        ]
    )  # the lab's study stays open (closed, it would refuse every change after)
    valid = [body for body, _ in BODIES.values()]
    headers = {"X-CSRF-Token": csrf_of(admin_client)}

    @fuzz_settings(EXAMPLES)
    @given(case=strategy, body=st.sampled_from(["drawn", "valid"]) | raw_bodies(valid))
    def one_case(case, body):
        own = BODIES.get(case.operation.path)
        content = body if isinstance(body, bytes) else None
        if body == "valid" and own is not None:
            content = json.dumps(own[0]).encode()
        response = send(admin_client, case, content=content, headers=headers)
        check_answer(case, response)

    one_case()
    after = snapshot(engine)
    _assert_every_change_audited(list(changes(before, after)), lab)
    assert_quiet_log(caplog, capfd)


def _variants(path: str, fixed: list[dict[str, Any]]) -> list[dict[str, Any] | None]:
    """Path parameters to fix for ``path``: none (all drawn), then each different set of
    the ``fixed`` values it takes."""
    names = PATH_PARAMETER.findall(path)
    taken = {tuple((name, values[name]) for name in names if name in values) for values in fixed}
    return [None, *(dict(chosen) for chosen in sorted(taken, key=repr) if chosen)]


def _action_of(table: str, column: str) -> tuple[str, ...]:
    action = AUDITED.get((table, column), ())
    return action if isinstance(action, tuple) else (action,)


def _assert_every_change_audited(found: list[Change], lab: Lab) -> None:
    entries = [change.row for change in found if change.table == "audit_entry"]
    assert all(change.before is None for change in found if change.table == "audit_entry")
    for entry in entries:
        assert (entry["experimenter_id"], entry["actor"]) == (lab.experimenter.id, lab.experimenter.name)
    actions = Counter(entry["action"] for entry in entries)
    explained: Counter[str] = Counter()
    for change in found:
        assert change.after is not None, f"a {change.table} row went: {change.before}"
        if change.table in ("audit_entry",):
            continue
        if change.table == "admin_session":
            assert change.columns == {"last_seen_at"}, "the login's last use, nothing else"
            continue
        if change.before is None:
            assert change.table in ADDED, f"a {change.table} row made: {change.after}"
            explained[ADDED[change.table]] += 1
            continue
        for column in sorted(change.columns):
            wanted = _action_of(change.table, column)
            was, now = change.before[column], change.row[column]
            assert wanted, (
                f"{change.table}.{column} of row {change.row.get('id')} changed: {was!r} -> {now!r}"
            )
            assert any(actions[name] for name in wanted), f"{change.table}.{column} changed without {wanted}"
    for action, count in explained.items():
        assert actions[action] == count, f"{count} rows added, {actions[action]} {action} entries"
    changed = {_action_of(change.table, column) for change in found for column in change.columns}
    for action in set(actions) - set(ADDED.values()):
        assert any(action in of for of in changed), f"an entry {action} without its change"
    assert set(actions) <= {
        *("study.settings", "study.contact", "study.close", "participant.add", "participant.note"),
        *("participant.withdraw", "participant.exclude", "participant.input_settings", "trial.invalidate"),
    }, actions
