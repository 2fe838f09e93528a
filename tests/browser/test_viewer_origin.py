"""The 3D view's pages never run another server's script (issue 17), in Debian's Chromium
on a real server and database.

A foreign viser server on loopback sends every client that connects a script
(viser's RunJavascriptMessage, which its client runs with ``Function()``) that would
mark the page. Each page that serves viser's client (a participant's trial view, a
sandbox session's, an experimenter's spectate view and a replay's, the last two
logged in) is opened with ``?websocket=`` naming that server: the server refuses the
address in words, nothing connects to the foreign server and nothing marks the page.
The view's own page, as served, may connect only to this site and runs no code a
server sends it.
"""

from __future__ import annotations

import json
import urllib.request

import pytest
import viser
from sqlmodel import Session
from viser import _messages

from server.background import running_server
from study.accounts.experimenters import create_experimenter
from study.storage.database import make_engine, upgrade
from tests.browser.conftest import DESKTOP, chromium
from tests.databases import sqlite_url
from tests.server.test_playback_api import _recorded_trial_fast
from tests.server.test_spectate import participant_at_trial
from tests.waiting import until

# Beside the other tests (not view3d): the views these pages draw, if any, are waited for
# only to connect (or be refused), never to draw at a rate.
pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

NAME, PASSWORD = "alice", "a long enough test password"
MARKER = "run by the foreign server"
PAYLOAD = f"window.top.document.title = {MARKER!r}; window.top.injected = true;"
"""What the foreign server has its clients run: marks the page (the top one, if framed)."""
TRIAL_S = 900.0
"""Trial time limit, reconnect grace and idle timeout of the module's server [s]: the
participant's trial stays live (and spectatable) all through the module, undriven."""
CONNECT_S = 8.0
"""How long a page is given to connect anywhere: viser's client connects within about a
second of loading, even on a loaded machine (measured on the code before the fix)."""
REFUSED = "connects only to its own socket on this server"


class ForeignServer:
    """A viser server on loopback that makes every client run PAYLOAD; counts its clients."""

    def __init__(self) -> None:
        self.server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        self.connected = 0
        self.server.on_client_connect(self._count)
        # A message kept in the scene's state: sent to each client as it connects.
        self.server._websock_server.queue_message(_messages.RunJavascriptMessage(source=PAYLOAD))

    def _count(self, _client) -> None:
        self.connected += 1

    @property
    def socket(self) -> str:
        return f"ws://127.0.0.1:{self.server.get_port()}"


@pytest.fixture(scope="module")
def foreign():
    served = ForeignServer()
    yield served
    served.server.stop()


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """A server on a new database with an experimenter's account, a participant whose
    trial runs, and a recorded trial: (its URL, the participant's id, their trial view's
    address, the recorded trial's id)."""
    folder = tmp_path_factory.mktemp("viewer-origin")
    url = sqlite_url(folder / "study.db")
    upgrade(url)
    engine = make_engine(url)
    with Session(engine) as session:
        create_experimenter(session, NAME, PASSWORD, actor="cli:test")
    _, participant_id, _, token = participant_at_trial(engine, time_limit_s=TRIAL_S)
    recorded = _recorded_trial_fast(engine)
    engine.dispose()
    environment = {
        "POINTANDGO_DATABASE_URL": url,
        "POINTANDGO_TRIAL_RECONNECT_GRACE_S": str(TRIAL_S),
        "POINTANDGO_SESSION_IDLE_TIMEOUT_S": str(TRIAL_S),
    }
    with running_server(log=folder / "server.log", environment=environment) as server:
        started = _post(f"{server}/api/p/{token}/trial")
        yield server, participant_id, started["viewer_url"], recorded


def _post(url: str, body: dict | None = None) -> dict:
    data = json.dumps(body or {}).encode()
    request = urllib.request.Request(url, data, {"content-type": "application/json"}, method="POST")
    with urllib.request.urlopen(request, timeout=120) as response:
        return json.loads(response.read())


@pytest.fixture(scope="module")
def experimenter(playwright, site):
    """A browser logged in as the experimenter."""
    server = site[0]
    with chromium(playwright) as browser:
        context = browser.new_context(viewport=DESKTOP)
        page = context.new_page()
        page.goto(f"{server}/admin/login")
        page.get_by_label("Name").fill(NAME)
        page.get_by_label("Password").fill(PASSWORD)
        page.get_by_role("button", name="Log in").click()
        page.wait_for_url(f"{server}/admin/", timeout=60_000)
        page.close()
        yield context


def _view_addresses(site, experimenter) -> dict[str, str]:
    """Each page that serves viser's client, by who opens it."""
    server, participant_id, trial_view, recorded = site
    sandbox = _post(f"{server}/api/sessions", {"scene": "banana", "system": "png"})
    page = experimenter.new_page()
    page.goto(f"{server}/admin/trials/{recorded}/replay")
    playback = page.evaluate(
        """async (url) => {
          const csrf = document.getElementById("replay").dataset.csrf;
          const answer = await fetch(url, {method: "POST", headers: {"X-CSRF-Token": csrf}});
          return answer.json();
        }""",
        f"/api/admin/trials/{recorded}/playback",
    )
    page.close()
    with urllib.request.urlopen(f"{server}/healthz", timeout=60) as answer:
        instance = json.loads(answer.read())["instance"]  # the spectated trial's, the server's own
    return {
        "participant": trial_view,
        "sandbox": f"/viewer/{sandbox['token']}/",
        "spectate": f"/admin/spectate/{instance}.{participant_id}/viewer/",
        "replay": playback["viewer_url"],
    }


def _marked(page) -> bool:
    return page.title() == MARKER or page.evaluate("window.injected === true")


def test_the_payload_runs_in_a_viser_client_that_connects_to_the_foreign_server(playwright, foreign):
    """The foreign server's own page: its client connects and runs the payload (so that
    the checks below, which see it not run, are checks of something)."""
    with chromium(playwright) as browser:
        page = browser.new_page(viewport=DESKTOP)
        page.goto(f"http://127.0.0.1:{foreign.server.get_port()}/")
        until(lambda: _marked(page), timeout_s=60.0, poll_s=0.2)
        assert foreign.connected >= 1


def test_no_view_page_connects_to_another_server_nor_runs_its_script(site, experimenter, foreign):
    """Every view page, opened at once, each with the foreign server in its address; then
    CONNECT_S for any of them to connect there."""
    server = site[0]
    at_start = foreign.connected
    pages, answers = {}, {}
    for who, address in _view_addresses(site, experimenter).items():
        pages[who] = experimenter.new_page()
        page_only = address.split("?")[0]  # whatever address the app gave the page
        answers[who] = pages[who].goto(f"{server}{page_only}?websocket={foreign.socket}")
    pages["replay"].wait_for_timeout(CONNECT_S * 1000)
    seen = {
        who: {
            "ran its script": _marked(page),
            "status": None if answers[who] is None else answers[who].status,
            "said why": REFUSED in page.content(),
        }
        for who, page in pages.items()
    }
    for page in pages.values():
        page.close()
    refused = {"ran its script": False, "status": 400, "said why": True}
    assert seen == dict.fromkeys(seen, refused)
    assert set(seen) == {"participant", "sandbox", "spectate", "replay"}
    assert foreign.connected == at_start, "no page connected to the foreign server"


WATCH_VIOLATIONS = """
window.violations = [];
document.addEventListener("securitypolicyviolation", (e) =>
  window.violations.push({directive: e.effectiveDirective, blocked: e.blockedURI}));
"""


def _violated(page, directive: str, blocked: str) -> bool:
    """Whether the page has refused something ``blocked`` starts, by ``directive``."""
    seen = page.evaluate("window.violations")
    return any(v["directive"] == directive and v["blocked"].startswith(blocked) for v in seen)


def test_the_view_as_served_connects_to_this_site_only(site, experimenter, foreign):
    """Its Content-Security-Policy: a socket to another server is refused by the
    browser, and the page's own inline scripts run by their hashes."""
    server, _, trial_view, _ = site
    before = foreign.connected
    page = experimenter.new_page()
    page.add_init_script(WATCH_VIOLATIONS)
    page.goto(f"{server}{trial_view}")
    opened = page.evaluate(
        """(socket) => new Promise((resolve) => {
          try {
            const ws = new WebSocket(socket);
            ws.onopen = () => resolve("open");
            ws.onerror = () => resolve("refused");
          } catch (error) { resolve(error.name); }
        })""",
        foreign.socket,
    )
    assert opened != "open"
    until(lambda: page.evaluate("document.querySelectorAll('canvas').length") > 0, timeout_s=60.0, poll_s=0.2)
    until(lambda: _violated(page, "connect-src", foreign.socket), timeout_s=60.0, poll_s=0.2)
    assert not _violated(page, "script-src-elem", "inline"), "its own inline scripts run, by their hashes"
    assert foreign.connected == before
    page.close()
