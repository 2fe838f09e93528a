"""The live session's sockets fuzzed with what no page sends: the input socket with text
that is not JSON, JSON that is not an object, unknown types, messages over the size
limit, axes that are NaN, infinite, huge, out of range or of the wrong length, nested
garbage, and binary frames; the viewer relay with binary garbage, camera reports that
are not finite, oversized frames and text.

What the sockets promise (docs/architecture.md, "The input websocket" and "The viewer
relay"; server/webapp/messages.py): a message that is not valid gets an ``error`` with
a short detail and changes nothing, a binary frame on the input socket closes it with
1003; the relay drops what it does not pass on "without a word". Either way the session
keeps running: a later valid input still drives it, and the log has no traceback. A
recorded trial's input socket, fuzzed the same way, leaves nothing of the fuzz in the
database (every row checked).

(Text with a lone surrogate is not sent: it cannot be UTF-8 on the wire, where uvicorn
closes such a frame with 1007 before the app sees it, and the test client would hand the
app a string no real server can.)"""

from __future__ import annotations

import json
import math
import time

import msgspec
import pytest
import viser
from fastapi.testclient import TestClient
from hypothesis import given
from hypothesis import strategies as st
from sqlmodel import Session, select
from starlette.websockets import WebSocketDisconnect

from server.settings import Settings
from server.webapp.app import create_app
from study.storage.tables import TickBatch
from study.ticklog import decode_batch
from tests.fuzz.fuzzing import assert_quiet_log, fuzz_settings, json_values
from tests.fuzz.rows import changes, snapshot
from tests.server.sockets import close_of, next_message
from tests.server.test_camera_relay import REPORT
from tests.waiting import until

EXAMPLES = 120
"""Messages in all (a few a millisecond each; a binary frame costs a new socket)."""
MAX_MESSAGE_BYTES = 4096
"""The input socket's limit (Settings.max_message_bytes' default, docs/architecture.md)."""
MAX_DETAIL_CHARS = 400
"""An error's detail names at most 5 problems and never the input (messages.py)."""
TYPES = ("input", "reset", "client", "view_shown")
"""The message types a page may send."""
VALID_INPUT = {"type": "input", "axes": [0.0, 0.0, 0.0]}


def _not_json() -> st.SearchStrategy[str]:
    def refused(text: str) -> bool:
        try:
            json.loads(text)
        except ValueError:
            return True
        return False

    return st.one_of(
        st.sampled_from(["", "{", '{"type": "input"', "[1, 2", "nan", "{'type': 'input'}", "input"]),
        st.text(max_size=40).filter(refused),
    )


def _bad_axes() -> st.SearchStrategy[object]:
    """Axes that are not three finite numbers within [-1, 1]."""
    out_of_range = st.one_of(
        st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 10**30, 1.0000001, -2]),
        st.floats(min_value=1.0, exclude_min=True) | st.floats(max_value=-1.0, exclude_max=True),
    )
    axis = st.floats(min_value=-1.0, max_value=1.0)
    three_with_one_bad = st.tuples(axis, axis, out_of_range, st.permutations(range(3))).map(
        lambda drawn: [drawn[:3][index] for index in drawn[3]]
    )
    not_numbers = st.lists(
        st.one_of(st.text(max_size=4), st.booleans(), st.none(), json_values()), min_size=3, max_size=3
    ).filter(
        lambda axes: (
            not all(isinstance(a, int | float) and not isinstance(a, bool) and -1 <= a <= 1 for a in axes)
        )
    )
    wrong_length = st.lists(axis, max_size=6).filter(lambda axes: len(axes) != 3)
    return st.one_of(
        three_with_one_bad, not_numbers, wrong_length, json_values().filter(lambda v: not isinstance(v, list))
    )


def bad_messages() -> st.SearchStrategy[str]:
    """Text messages that break the documented contract, each in one way or more."""
    not_object = json_values().filter(lambda value: not isinstance(value, dict)).map(json.dumps)
    unknown_type = st.builds(
        lambda kind, rest: json.dumps({**rest, "type": kind}),
        st.one_of(st.text(max_size=12), json_values()).filter(lambda kind: kind not in TYPES),
        st.dictionaries(st.text(max_size=6), json_values(), max_size=3),
    )
    bad_input = st.builds(
        lambda axes, extra: json.dumps({"type": "input", "axes": axes, **extra}, allow_nan=True),
        _bad_axes(),
        st.just({}) | st.dictionaries(st.sampled_from(["buttons", "extra", "t"]), json_values(), max_size=2),
    )
    oversized = st.integers(min_value=MAX_MESSAGE_BYTES + 1, max_value=4 * MAX_MESSAGE_BYTES).map(
        lambda size: json.dumps(VALID_INPUT) + " " * (size - len(json.dumps(VALID_INPUT)))
    )
    return st.one_of(_not_json(), not_object, unknown_type, bad_input, oversized)


@pytest.fixture
def sandbox():
    with TestClient(create_app(Settings(viewer=False, max_sessions=2))) as client:
        created = client.post("/api/sessions", json={"scene": "cabinet", "system": "png", "seed": 2})
        assert created.status_code == 201, created.text
        yield client, created.json()


def test_the_input_socket_answers_bad_messages_in_words_and_the_session_drives_on(sandbox, caplog, capfd):
    client, session = sandbox
    state_url, input_url = session["state_url"], session["input_url"]
    start_q = client.get(state_url).json()["q"]
    sockets = [client.websocket_connect(input_url).__enter__()]

    @fuzz_settings(EXAMPLES)
    @given(message=bad_messages() | st.binary(min_size=1, max_size=64))
    def one_message(message):
        socket = sockets[-1]
        if isinstance(message, bytes):
            socket.send_bytes(message)
            closed = close_of(socket)
            assert (closed.code, closed.reason) == (1003, "This socket takes JSON text messages only.")
            sockets.append(client.websocket_connect(input_url).__enter__())
            return
        socket.send_text(message)
        detail = next_message(socket, "error")["detail"]
        assert isinstance(detail, str)
        assert detail.strip()
        assert "\n" not in detail, detail
        assert len(detail) <= MAX_DETAIL_CHARS, detail

    try:
        one_message()
        moved = max(abs(a - b) for a, b in zip(client.get(state_url).json()["q"], start_q, strict=True))
        assert moved < 1e-3, "no bad message moved the arm"
        socket = sockets[-1]
        socket.send_text(json.dumps({**VALID_INPUT, "buttons": ["mode"]}))
        socket.send_text(json.dumps(VALID_INPUT))
        deadline = time.monotonic() + 5.0
        while next_message(socket, "hud")["mode_switches"] != 1:
            assert time.monotonic() < deadline, "a valid input after the fuzz drives the session"
    finally:
        for socket in sockets:
            socket.__exit__(None, None, None)
    assert client.get(state_url).json()["mode_switches"] == 1
    assert client.app.state.sessions.get(session["token"]).responding
    assert_quiet_log(caplog, capfd)


def _garbage_frames() -> st.SearchStrategy[bytes]:
    """What a viser client never sends: bytes that are not msgpack, msgpack of anything,
    camera reports with a field not finite or missing or of the wrong type, and frames
    over the relay's 4096 bytes."""
    report_fields = sorted(set(REPORT) - {"type"})
    broken_report = st.builds(
        lambda name, value: msgspec.msgpack.encode({**REPORT, name: value}),
        st.sampled_from(report_fields),
        st.sampled_from([math.nan, math.inf, [math.nan] * 3, [math.inf, 0.0, 0.0], "0", None, [], 1e300]),
    )
    missing = st.sampled_from(report_fields).map(
        lambda name: msgspec.msgpack.encode({key: value for key, value in REPORT.items() if key != name})
    )
    packed_garbage = json_values().map(lambda value: msgspec.msgpack.encode(_packable(value)))
    oversized = st.integers(min_value=4097, max_value=70_000).map(lambda size: b"\x81" * size)
    return st.one_of(st.binary(max_size=64), packed_garbage, broken_report, missing, oversized)


def _packable(value: object) -> object:
    """``value`` with what msgpack cannot hold replaced: lone surrogates (its strings are
    UTF-8) and integers beyond 64 bits (as floats)."""
    if isinstance(value, int) and not isinstance(value, bool) and not -(2**63) <= value < 2**64:
        return float(value)
    if isinstance(value, str):
        return value.encode("utf-8", "replace").decode()
    if isinstance(value, list):
        return [_packable(item) for item in value]
    if isinstance(value, dict):
        return {_packable(key): _packable(item) for key, item in value.items()}
    return value


def test_the_viewer_relay_drops_garbage_and_the_view_and_session_go_on(caplog, capfd):
    protocol = f"viser-v{viser.__version__}"
    with TestClient(create_app(Settings(max_sessions=2))) as client:
        session = client.post("/api/sessions", json={"scene": "rotation", "system": "png"}).json()
        with client.websocket_connect(f"/viewer/{session['token']}", subprotocols=[protocol]) as view:
            assert view.receive_bytes(), "the relay carries the session's scene"

            @fuzz_settings(EXAMPLES)
            @given(frame=_garbage_frames() | st.text(max_size=64))
            def one_frame(frame):
                if isinstance(frame, bytes):
                    view.send_bytes(frame)
                else:
                    view.send_text(frame)

            one_frame()
            with client.websocket_connect(session["input_url"]) as page:
                page.send_text(json.dumps({**VALID_INPUT, "buttons": ["mode"]}))
                page.send_text(json.dumps(VALID_INPUT))
                deadline = time.monotonic() + 5.0
                while next_message(page, "hud")["mode_switches"] != 1:
                    assert time.monotonic() < deadline, "the session drives on after the garbage"
            view.send_bytes(msgspec.msgpack.encode(REPORT))  # a good report still goes through
            try:
                assert view.receive_bytes(), "and the view still comes"
            except WebSocketDisconnect as closed:
                raise AssertionError(f"the relay closed on garbage: {closed.code} {closed.reason}") from None
        assert client.app.state.sessions.get(session["token"]).responding
    assert_quiet_log(caplog, capfd)


TRIAL_EXAMPLES = 40
"""Bad messages sent into a recorded trial's input socket (each answered in words)."""


def test_a_recorded_trials_input_socket_stores_nothing_of_the_fuzz(client, lab, engine, caplog, capfd):
    """Into a study trial's socket, whose input the trial's log records: every bad message
    is refused in words, and the database then holds the trial as a participant who sent
    only a neutral stick would have it: the trial, its tick batches and its start and
    view_shown events, each tick's input neutral, the participant last seen then, and no
    other row added, changed or gone."""
    person = lab.people["b1-trial-1"]
    before = snapshot(engine)
    started = client.post(f"/api/p/{person.token}/trial")
    assert started.status_code == 200, started.text
    trial_id = started.json()["trial"]
    with client.websocket_connect(started.json()["input_url"]) as socket:

        @fuzz_settings(TRIAL_EXAMPLES)
        @given(message=bad_messages())
        def one_message(message):
            socket.send_text(message)
            detail = next_message(socket, "error")["detail"]
            assert isinstance(detail, str)
            assert detail.strip()
            assert len(detail) <= MAX_DETAIL_CHARS

        one_message()
        socket.send_text(json.dumps(VALID_INPUT))  # the first input starts the trial's clock
        while next_message(socket, "hud")["t"] < 1.5:  # a batch of ticks stored (one a second)
            pass

    def stored() -> list[TickBatch]:
        with Session(engine) as session:
            return list(session.exec(select(TickBatch).where(TickBatch.trial_id == trial_id)))

    until(stored, timeout_s=10.0)
    after = snapshot(engine)
    added = list(changes(before, after))
    seen = [change for change in added if change.table == "participant"]
    assert [(change.row["id"], change.columns) for change in seen] == [(person.id, {"last_seen_at"})]
    added = [change for change in added if change.table != "participant"]
    assert {change.table for change in added} == {"trial", "tick_batch", "trial_event"}
    assert all(change.before is None for change in added), "no other row changed or gone"
    (trial,) = [change.row for change in added if change.table == "trial"]
    assert (trial["id"], trial["participant_id"], trial["step_key"]) == (trial_id, person.id, "b1-trial-1")
    assert all(change.row["trial_id"] == trial_id for change in added if change.table != "trial")
    events = [change.row for change in added if change.table == "trial_event"]
    assert sorted(event["kind"] for event in events) == ["start", "view_shown"]
    records = [record for batch in stored() for record in decode_batch(batch.data)]
    assert all(record["axes"] == [0.0, 0.0, 0.0] and not record["buttons"] for record in records)
    assert_quiet_log(caplog, capfd)
