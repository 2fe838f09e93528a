"""`pointandgo serve` starts a real server on a port."""

import json
import time
import urllib.request

import pytest

from server.background import running_server


@pytest.fixture
def server_url():
    with running_server() as url:
        yield url


def test_serve_answers_on_its_port(server_url):
    request = urllib.request.Request(
        f"{server_url}/api/sessions",
        data=json.dumps({"scene": "rotation", "system": "png"}).encode(),
        headers={"content-type": "application/json"},
    )
    with urllib.request.urlopen(request, timeout=10) as response:
        assert response.status == 201
        created = json.loads(response.read())
    time.sleep(0.3)
    with urllib.request.urlopen(f"{server_url}{created['state_url']}", timeout=10) as response:
        state = json.loads(response.read())
    assert state["scene"] == "rotation"
    assert state["t"] > 0.1
