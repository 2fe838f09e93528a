"""Issue 19, faults: a viewer that reads slowly, or not at all (a stalled browser tab, a
client gone quiet without closing), slows neither its session's physics nor anyone
else's. Two bots do a trial each, one watching its view; two more clients open the
other's view with a socket buffer of a few frames: one takes a message every two
seconds, the other none. Both sessions keep real time (the server's own figure, read
as an experimenter reads it), the watching bot still gets its frames, and both trials
end as usual."""

import asyncio
import contextlib
import json
import socket
import threading
import time
import urllib.request

import pytest
import websockets
from pwdlib import PasswordHash

from server.background import running_server
from server.bot.admin import AdminApi
from server.bot.view import SUBPROTOCOL
from study.accounts import passwords
from study.storage.database import make_engine
from tests.bot.bot_study import in_recorded_trial, make_participants, start_bot
from tests.server.admin import CHEAP_ARGON2, make_account
from tests.waiting import until

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

LIMIT_S = 11.0
REAL_TIME = 0.75
"""The lowest real-time factor of a session that keeps real time, over the trial: its
simulated time against the wall's, from the first to the last look. A session held up
by a viewer that takes a message every READ_EVERY_S would fall to a half or less; the
test workers beside it on a two-core machine cost it some 5 % (0.947 seen), and 15 %
when more ran beside them (0.848)."""
NO_STALL = 0.6
"""The lowest real-time factor over any one second (as the server measures it): a moment
of a loaded machine costs a second some percent, a session held up by its viewer would
lose whole seconds."""
RECEIVE_BUFFER = 4096
"""The stalled client's socket buffer [bytes]: a few frames' worth."""
READ_EVERY_S = 2.0
WATCHED_FPS = 15.0
"""The watching bot's view, at least: a view held up by the stalled one would get one
frame every READ_EVERY_S, 0.5 a second. The display sends 60: 47.8 were seen with three
test workers beside it, and 27.4 on a machine loaded more (fresh clone, dev.py test),
which failed the two thirds of 60 this asked before."""


def _post(url: str) -> dict:
    request = urllib.request.Request(url, b"{}", {"content-type": "application/json"})
    with urllib.request.urlopen(request, timeout=30) as answer:
        return json.loads(answer.read())


async def _read_slowly(
    ws_url: str, until_closed: threading.Event, got: list[int], opened: threading.Event, reads: bool = True
) -> None:
    """Open the view as a viser client does, with a small receive buffer (``opened`` set
    once it is), and take one message every READ_EVERY_S (``reads``; else none): at most
    one more waits in the client's queue, and the rest backs up into the connection,
    towards the server. ``got``: each message's size."""
    host, port = ws_url.split("//", 1)[1].split("/", 1)[0].rsplit(":", 1)
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
    sock.connect((host, int(port)))
    async with websockets.connect(
        ws_url, sock=sock, subprotocols=[websockets.Subprotocol(SUBPROTOCOL)], max_queue=1, max_size=None
    ) as view:
        opened.set()
        while not until_closed.is_set():
            if reads:
                with contextlib.suppress(TimeoutError):
                    got.append(len(await asyncio.wait_for(view.recv(), timeout=READ_EVERY_S)))
            await asyncio.sleep(READ_EVERY_S)


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_viewer_that_reads_slowly_slows_no_session(database_url, tmp_path, monkeypatch):
    monkeypatch.setattr(passwords, "_hasher", PasswordHash((CHEAP_ARGON2,)))
    engine = make_engine(database_url)
    account = make_account(engine)
    engine.dispose()
    stalled, watching = make_participants(database_url, count=2, systems=["cartesian"], limit_s=LIMIT_S)
    log = tmp_path / "server.log"
    lowest: dict[int, float] = {}
    seen: dict[int, list[tuple[float, float]]] = {}  # trial -> (wall [s], simulated [s]) looks
    with running_server(log=log, environment={"POINTANDGO_DATABASE_URL": database_url}) as url:
        admin = AdminApi(url, account.name, account.password)
        bots = [start_bot(url, stalled, view=False, speed=1.0), start_bot(url, watching, speed=1.0)]
        until(lambda: in_recorded_trial(url, stalled), timeout_s=60.0)
        joined = _post(f"{url}/api/p/{stalled}/trial")  # a second tab joins the running trial
        stop = threading.Event()
        viewer_url = url.replace("http", "ws", 1) + joined["viewer_url"].rstrip("/")
        got: list[int] = []
        opened = [threading.Event(), threading.Event()]
        readers = [
            threading.Thread(target=lambda: asyncio.run(_read_slowly(viewer_url, stop, got, opened[0]))),
            threading.Thread(
                target=lambda: asyncio.run(_read_slowly(viewer_url, stop, [], opened[1], reads=False))
            ),
        ]
        reading_since = time.monotonic()
        for reader in readers:
            reader.start()
        try:
            deadline = time.monotonic() + LIMIT_S + 5.0
            while any(bot.poll() is None for bot in bots) and time.monotonic() < deadline:
                for session in admin.live_sessions():
                    rtf = session["real_time_factor"]
                    if (
                        session["trial_id"] is not None
                        and session["started"]
                        and rtf is not None
                        and session["t"] > 1.0
                    ):
                        lowest[session["trial_id"]] = min(rtf, lowest.get(session["trial_id"], rtf))
                        seen.setdefault(session["trial_id"], []).append((time.monotonic(), session["t"]))
                time.sleep(0.25)
        finally:
            stop.set()
            for reader in readers:
                reader.join()
            read_for_s = time.monotonic() - reading_since
        results = [bot.communicate(timeout=120) for bot in bots]
    for bot, (_, err) in zip(bots, results, strict=True):
        assert bot.returncode == 0, err[-2000:]
    lines = [[json.loads(text) for text in out.splitlines()] for out, _ in results]
    trials = [next(x for x in bot_lines if x.get("step") == "b1-trial-1") for bot_lines in lines]
    assert [trial["outcome"] in ("success", "timeout") for trial in trials] == [True, True]
    assert joined["trial"] == trials[0]["trial"], "the stalled viewer watched the first bot's trial"
    for trial in trials:
        (wall_0, t_0), *_, (wall_1, t_1) = seen[trial["trial"]]
        assert (t_1 - t_0) / (wall_1 - wall_0) >= REAL_TIME, (trial["trial"], seen[trial["trial"]])
        assert lowest[trial["trial"]] >= NO_STALL, (trial["trial"], lowest)
    assert trials[1]["view_fps"] >= WATCHED_FPS
    assert all(event.is_set() for event in opened), "both stalled clients had the view open"
    # the stall was real: the slow client took a message now and then (one every 2 s for
    # as long as it read, which runs past the trials by the bots' ends), the bot hundreds
    assert 0 < len(got) <= read_for_s / READ_EVERY_S + 1
    assert 20 * len(got) < trials[1]["frames"]
    assert "Traceback" not in log.read_text()
