"""An experimenter's open view (a spectate or a replay socket) ends with its login
(issue 17): logged out, or the account disabled by the CLI from another process, the
socket is closed within a bound, on a real server (uvicorn in its own process)."""

from __future__ import annotations

import re
import time

import httpx2 as httpx
import pytest
import websockets
from sqlmodel import Session
from websockets.sync.client import connect

from server.background import running_server
from server.webapp.routes.viewer import LOGIN_ENDED
from server.webapp.security.cookies import ADMIN_COOKIE
from server.webapp.security.websockets import LOGIN_RECHECK_S
from study.accounts.experimenters import disable_experimenter
from study.storage.database import make_engine, upgrade
from tests.databases import sqlite_url
from tests.server.admin import PASSWORD, log_in, make_account
from tests.server.test_spectate import participant_at_trial

VISER_PROTOCOL = websockets.Subprotocol("viser-v1.1.1")
TRIAL_S = 600.0
"""The trial's time limit, reconnect grace and idle timeout [s]: it stays live, undriven."""
CLOSE_SLACK_S = 5.0
"""Beyond LOGIN_RECHECK_S: the check's own read and the close, on a loaded 2-core machine."""
CONNECT_TIMEOUT_S = 60.0


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """A server whose participant's trial runs; its URL, the database's URL, the
    participant's id and the server's log."""
    folder = tmp_path_factory.mktemp("sockets-end")
    url = sqlite_url(folder / "study.db")
    upgrade(url)
    engine = make_engine(url)
    for name in ("alice", "bob", "carol"):
        make_account(engine, name)
    _, participant_id, _, token = participant_at_trial(engine, time_limit_s=TRIAL_S)
    engine.dispose()
    environment = {
        "POINTANDGO_DATABASE_URL": url,
        "POINTANDGO_TRIAL_RECONNECT_GRACE_S": str(TRIAL_S),
        "POINTANDGO_SESSION_IDLE_TIMEOUT_S": str(TRIAL_S),
    }
    with running_server(log=folder / "server.log", environment=environment) as server:
        started = httpx.post(f"{server}/api/p/{token}/trial", timeout=120)
        assert started.status_code == 200, started.text
        yield server, url, participant_id, folder / "server.log"


def _logged_in(server: str, name: str) -> httpx.Client:
    client = httpx.Client(base_url=server, timeout=60)
    assert log_in(client, name, PASSWORD).status_code == 303  # type: ignore[arg-type]
    return client


def _spectate(server: str, client: httpx.Client, participant_id: int):
    instance = client.get("/healthz").json()["instance"]  # what it is watched on
    socket = connect(
        server.replace("http", "ws", 1) + f"/admin/spectate/{instance}.{participant_id}/viewer",
        subprotocols=[VISER_PROTOCOL],
        additional_headers={"Cookie": f"{ADMIN_COOKIE}={client.cookies[ADMIN_COOKIE]}"},
        open_timeout=CONNECT_TIMEOUT_S,
    )
    assert len(socket.recv(timeout=CONNECT_TIMEOUT_S)) > 0, "the trial's scene comes"
    return socket


def _closed_within(socket, bound_s: float) -> tuple[int | None, float]:
    """Read the view until the server closes it: the close code and how long it took [s]."""
    began = time.monotonic()
    try:
        while time.monotonic() - began < bound_s:
            socket.recv(timeout=bound_s)
    except websockets.ConnectionClosed as closed:
        return (closed.rcvd.code if closed.rcvd else None), time.monotonic() - began
    except TimeoutError:
        pass
    return None, time.monotonic() - began


def _log_out(client: httpx.Client) -> None:
    page = client.get("/admin/")
    csrf = re.search(r'name="csrf_token" value="([^"]+)"', page.text)
    assert csrf is not None
    assert client.post("/admin/logout", data={"csrf_token": csrf.group(1)}).status_code == 303


def test_a_spectate_view_closes_when_its_experimenter_logs_out(site):
    server, _, participant_id, _ = site
    client = _logged_in(server, "alice")
    socket = _spectate(server, client, participant_id)
    _log_out(client)
    code, took_s = _closed_within(socket, LOGIN_RECHECK_S + CLOSE_SLACK_S)
    assert code == LOGIN_ENDED.code, "closed, saying the login has ended"
    assert took_s <= LOGIN_RECHECK_S + CLOSE_SLACK_S


def test_a_spectate_view_closes_when_its_account_is_disabled_from_the_cli(site):
    server, database_url, participant_id, _ = site
    client = _logged_in(server, "bob")
    socket = _spectate(server, client, participant_id)
    engine = make_engine(database_url)
    with Session(engine) as session:
        disable_experimenter(session, "bob", actor="cli:test")
    engine.dispose()
    code, took_s = _closed_within(socket, LOGIN_RECHECK_S + CLOSE_SLACK_S)
    assert code == LOGIN_ENDED.code, "closed, saying the login has ended"
    assert took_s <= LOGIN_RECHECK_S + CLOSE_SLACK_S


def test_a_view_whose_browser_went_without_a_word_ends_without_an_error_logged(site):
    """A browser that leaves (a closed tab, a dropped network) sends no close frame; the
    relay then ends and closes its side into a gone client, which is no error of the
    app's (uvicorn says ClientDisconnected; it was logged as a traceback)."""
    server, _, participant_id, log = site
    client = _logged_in(server, "carol")
    socket = _spectate(server, client, participant_id)
    socket.socket.close()  # no close frame: the connection just drops
    began = time.monotonic()
    while time.monotonic() - began < LOGIN_RECHECK_S + CLOSE_SLACK_S:
        time.sleep(0.2)  # the relay notices the drop and ends; nothing to wait on from here
    assert "Exception in ASGI application" not in log.read_text()
