"""The live sessions' health for an experimenter (GET /api/admin/live-sessions): each
running session with its loop's figures, named by what it runs and never by its token."""

import time

import psutil
from fastapi.testclient import TestClient

from server.settings import Settings
from server.webapp.app import create_app
from tests.server.admin import log_in
from tests.waiting import until


def test_each_running_session_reports_its_health_and_never_its_token(database_url, experimenter):
    app = create_app(Settings(viewer=False, max_sessions=3, database_url=database_url, instance="lab-1"))
    with TestClient(app) as client:
        assert client.get("/api/admin/live-sessions").status_code == 401  # logged out
        assert log_in(client, experimenter.name, experimenter.password).status_code == 303
        assert client.get("/api/admin/live-sessions").json() == {"instance": "lab-1", "sessions": []}
        token = client.post("/api/sessions", json={"scene": "banana", "system": "cartesian"}).json()["token"]
        with client.websocket_connect(f"/ws/sessions/{token}/input") as socket:
            deadline = time.monotonic() + 1.5
            while time.monotonic() < deadline:  # the stick pushed, at about 50 Hz
                socket.send_json({"type": "input", "axes": [0.0, 0.5, 0.0]})
                time.sleep(0.02)
            until(lambda: client.get("/api/admin/live-sessions").json()["sessions"][0]["t"] > 1.0)
            answer = client.get("/api/admin/live-sessions")
        assert token.partition(".")[2] not in answer.text, "the secret after the instance's name"
        (session,) = answer.json()["sessions"]
        assert (session["trial_id"], session["scene"], session["system"]) == (None, "banana", "cartesian")
        assert session["started"] is True
        # a session process of its own, running in about real time, its ticks timed
        process = psutil.Process(session["pid"])
        assert process.pid != psutil.Process().pid
        assert process.is_running()
        assert 0.8 < session["real_time_factor"] < 1.2
        assert 0.0 < session["tick_cost_ms"]["p50"] <= session["tick_cost_ms"]["p95"] < 10.0
        assert session["input_to_view_ms"] is None  # this server draws no view
        assert session["frames_sent"] is None
        client.delete(f"/api/sessions/{token}")
        assert client.get("/api/admin/live-sessions").json() == {"instance": "lab-1", "sessions": []}
