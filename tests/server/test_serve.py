"""`pointandgo serve` starts a real server on a port."""

import contextlib
import json
import socket
import subprocess
import sys
import time
import urllib.request

import pytest


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def running_server(*options: str):
    """`pointandgo serve` on a free loopback port, for as long as the block runs; its URL."""
    port = _free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "server.cli", "serve", "--port", str(port), *options],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:
                urllib.request.urlopen(f"{url}/docs", timeout=1)
                break
            except OSError:
                time.sleep(0.2)
        yield url
    finally:
        process.terminate()
        process.wait(timeout=10)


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
