"""A flood of failed logins beside a live session: the session's real-time factor, the
web server's memory and how the other routes answer, while 200 failed logins arrive at
once from 200 addresses.

    python benchmarks/login_flood.py [--logins 200] [--scene cereal]

Starts `pointandgo serve` in its own process on a study database of its own (in a
temporary folder), with one experimenter account (real argon2 parameters), one live
sandbox session driven by a 60 Hz input client, and FORWARDED_ALLOW_IPS=127.0.0.1, so
that uvicorn takes each login's address from its X-Forwarded-For header. Every login
comes from loopback; the forwarded addresses are from 198.18.0.0/15 (RFC 2544's range
for benchmarks), the experimenter's own from 198.19.255.1, an address with no failures.

Each flood login loads the login form (its cookie and token) and sends a wrong password
for a name of its own. One second into the flood, the experimenter logs in with the
right password, and again from another clean address once the flood has its answers.
Throughout, the session's state (its loop's real-time factor over the last second) is
read every 0.25 s, and how long that read takes is the latency of a route that is not
the login's.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import re
import tempfile
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import psutil
import websockets
from process_memory import MB, processes  # beside this script
from sqlmodel import Session

from server.background import running_server
from study.accounts.experimenters import create_experimenter
from study.storage.database import make_engine, upgrade

NAME = "alice"
PASSWORD = "the experimenter's own long password"
SAMPLE_S = 0.25
"""The session's state is read this often [s]."""
BEFORE_S = 3.0
"""How long the session runs before the flood, for its figures at rest [s]."""
AFTER_S = 3.0
"""How long it is watched after the last flood login has its answer [s]."""
EXPERIMENTER_AFTER_S = 1.0
"""The experimenter logs in this long after the flood starts [s]."""
INPUT_HZ = 60.0
TIMEOUT_S = 120.0
"""A request of the flood gives up after this long [s]."""
NO_ANSWER = 0
"""The status counted for a request that had no answer within TIMEOUT_S."""
STATE_TIMEOUT_S = 5.0
"""A read of the session's state gives up after this long [s] (it answers in
milliseconds when the server is well)."""


class _Unredirected(urllib.request.HTTPRedirectHandler):
    def redirect_request(self, *args: object, **kwargs: object) -> None:
        return None  # a 303 after a login is the answer itself


_opener = urllib.request.build_opener(_Unredirected)


def log_in(server: str, address: str, name: str, password: str) -> tuple[int, float]:
    """One login from the forwarded ``address``, as a browser sends it: the form, then the
    post. Its status and how long the post took [s]."""
    headers = {"X-Forwarded-For": address}
    try:
        with _opener.open(
            urllib.request.Request(f"{server}/admin/login", headers=headers), timeout=TIMEOUT_S
        ) as form:
            page = form.read().decode()
            cookie = form.headers["Set-Cookie"].split(";", 1)[0]
    except urllib.error.HTTPError as error:
        return error.code, math.nan
    except OSError:
        return NO_ANSWER, math.nan
    token = re.search(r'name="csrf_token" value="([^"]+)"', page)
    assert token is not None, "the login form has no token"
    body = urllib.parse.urlencode({"name": name, "password": password, "csrf_token": token.group(1)})
    post = urllib.request.Request(
        f"{server}/admin/login",
        body.encode(),
        {**headers, "Cookie": cookie, "Content-Type": "application/x-www-form-urlencoded"},
    )
    begun = time.monotonic()
    try:
        with _opener.open(post, timeout=TIMEOUT_S) as answer:
            return answer.status, time.monotonic() - begun
    except urllib.error.HTTPError as error:
        return error.code, time.monotonic() - begun
    except OSError:  # no answer within TIMEOUT_S
        return NO_ANSWER, time.monotonic() - begun


def json_of(
    url: str, body: dict[str, object] | None = None, timeout_s: float = TIMEOUT_S
) -> dict[str, object]:
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(url, data, {"content-type": "application/json"})
    with urllib.request.urlopen(request, timeout=timeout_s) as response:
        return dict(json.loads(response.read()))


@dataclass
class Watch:
    """What the watcher saw: (time since start [s], real-time factor, state read [s],
    web server RSS [bytes])."""

    samples: list[tuple[float, float, float, int]] = field(default_factory=list)
    stop: threading.Event = field(default_factory=threading.Event)

    def during(self, start_s: float, end_s: float) -> list[tuple[float, float, float, int]]:
        return [s for s in self.samples if start_s <= s[0] <= end_s]


def watch(server: str, token: str, pid: int, seen: Watch, origin_s: float) -> None:
    """Reads the session's state every SAMPLE_S; a read that gets no answer within
    STATE_TIMEOUT_S is a sample without a real-time factor (NaN)."""
    process = psutil.Process(pid)
    while not seen.stop.is_set():
        begun = time.monotonic()
        try:
            state = json_of(f"{server}/api/sessions/{token}/state", timeout_s=STATE_TIMEOUT_S)
            rtf = float(state["real_time_factor"])  # type: ignore[arg-type]
        except (OSError, urllib.error.URLError):
            rtf = math.nan
        read_s = time.monotonic() - begun
        try:
            rss = process.memory_info().rss
        except psutil.NoSuchProcess:
            return
        seen.samples.append((begun - origin_s, rtf, read_s, rss))
        seen.stop.wait(max(0.0, SAMPLE_S - read_s))


async def _drive(url: str, stop: threading.Event, dropped: list[str]) -> None:
    try:
        async with websockets.connect(url) as socket:
            start = time.monotonic()
            while not stop.is_set():
                elapsed = time.monotonic() - start
                axes = [0.3 * math.sin(elapsed), 0.6 if int(elapsed) % 2 == 0 else 0.0, 0.0]
                await socket.send(json.dumps({"type": "input", "axes": axes}))
                await asyncio.sleep(1 / INPUT_HZ)
    except websockets.ConnectionClosed as closed:
        dropped.append(str(closed))


@contextlib.contextmanager
def flood_server() -> Iterator[str]:
    with tempfile.TemporaryDirectory(prefix="pointandgo-bench-") as folder:
        url = f"sqlite:///{folder}/study.db"
        upgrade(url)
        engine = make_engine(url)
        with Session(engine) as session:
            create_experimenter(session, NAME, PASSWORD, actor="cli:benchmark")
        engine.dispose()
        environment = {"POINTANDGO_DATABASE_URL": url, "FORWARDED_ALLOW_IPS": "127.0.0.1"}
        with running_server(environment=environment) as server:
            yield server


def flood_address(n: int) -> str:
    return f"198.18.{n // 250}.{n % 250 + 1}"


def run(server: str, logins: int, scene: str) -> None:
    (pid,) = processes()["web server"]
    token = str(json_of(f"{server}/api/sessions", {"scene": scene, "system": "png"})["token"])
    stop_input = threading.Event()
    seen = Watch()
    origin_s = time.monotonic()
    ws = server.replace("http", "ws", 1)
    dropped: list[str] = []
    input_url = f"{ws}/ws/sessions/{token}/input"
    driver = threading.Thread(target=lambda: asyncio.run(_drive(input_url, stop_input, dropped)))
    watcher = threading.Thread(target=watch, args=(server, token, pid, seen, origin_s))
    driver.start()
    watcher.start()
    time.sleep(BEFORE_S)
    flood_start_s = time.monotonic() - origin_s

    def experimenter() -> tuple[int, float]:
        time.sleep(EXPERIMENTER_AFTER_S)
        return log_in(server, "198.19.255.1", NAME, PASSWORD)

    with ThreadPoolExecutor(max_workers=logins + 1) as pool:
        own = pool.submit(experimenter)
        answers = list(
            pool.map(lambda n: log_in(server, flood_address(n), f"guess-{n}", "wrong"), range(logins))
        )
    flood_end_s = time.monotonic() - origin_s
    after_code, after_s = log_in(server, "198.19.255.2", NAME, PASSWORD)
    time.sleep(AFTER_S)
    seen.stop.set()
    watcher.join()
    stop_input.set()
    driver.join()
    with contextlib.suppress(OSError):
        urllib.request.urlopen(urllib.request.Request(f"{server}/api/sessions/{token}", method="DELETE"))

    rest = seen.during(0.0, flood_start_s)
    flood = seen.during(flood_start_s, flood_end_s)
    after = seen.during(flood_end_s, math.inf)
    codes = Counter(code for code, _ in answers)
    own_code, own_s = own.result()
    print(f"{logins} failed logins from {logins} forwarded addresses, scene {scene}, one live session")
    print(
        f"flood: {flood_end_s - flood_start_s:.1f} s until every login had its answer; answers {dict(codes)}"
    )
    print(f"the experimenter's right password from a clean address: {own_code} in {own_s:.2f} s", end=" ")
    print(f"(during the flood), {after_code} in {after_s:.2f} s (just after)")
    rtf_rest = np.array([s[1] for s in rest[2:]])  # the first second's window is filling
    rtf_flood = np.array([s[1] for s in flood])
    unanswered = int(np.isnan(rtf_flood).sum())
    print(
        f"real-time factor: at rest mean {np.nanmean(rtf_rest):.3f} min {np.nanmin(rtf_rest):.3f};", end=" "
    )
    print(f"during the flood mean {np.nanmean(rtf_flood):.3f} min {np.nanmin(rtf_flood):.3f}", end=" ")
    print(f"({unanswered} of {len(rtf_flood)} reads unanswered within {STATE_TIMEOUT_S:.0f} s)")
    reads_ms = 1e3 * np.array([s[2] for s in flood])
    median_ms, max_ms = np.median(reads_ms), reads_ms.max()
    print(f"the session's state read during the flood: median {median_ms:.0f} ms, max {max_ms:.0f} ms")
    print(f"the input socket: {'dropped: ' + dropped[0] if dropped else 'kept'}")
    rss = [s[3] / MB for s in seen.samples]
    print(
        f"web server RSS: before {rest[-1][3] / MB:.0f} MB, peak {max(rss):.0f} MB,"
        f" after {after[-1][3] / MB:.0f} MB"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--logins", type=int, default=200)
    parser.add_argument("--scene", default="cereal")
    args = parser.parse_args()
    with flood_server() as server:
        warm_up = json_of(f"{server}/api/sessions", {"scene": args.scene, "system": "png"})["token"]
        urllib.request.urlopen(urllib.request.Request(f"{server}/api/sessions/{warm_up}", method="DELETE"))
        run(server, args.logins, args.scene)


if __name__ == "__main__":
    main()
