"""A real `pointandgo serve` closes a connection whose request headers never finish
(issue 17, item 6: uvicorn alone held it open for ever), and says at start whether
the sandbox is on."""

import socket
import time
import urllib.request

import pytest

from server.background import running_server

HEADER_TIMEOUT_S = 1.0
WAIT_S = 10.0
"""Longest wait for the server to close a connection (the test fails after it)."""


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    log = tmp_path_factory.mktemp("serve") / "server.log"
    environment = {"POINTANDGO_REQUEST_HEADER_TIMEOUT_S": str(HEADER_TIMEOUT_S)}
    with running_server(log=log, environment=environment) as url:
        yield url, log


def _connection(url: str) -> socket.socket:
    host, port = url.removeprefix("http://").split(":")
    connection = socket.create_connection((host, int(port)), timeout=WAIT_S)
    return connection


def _closed_after_s(connection: socket.socket) -> float:
    """How long the server took to close the connection (nothing is answered before)."""
    start = time.monotonic()
    received = b""
    while chunk := connection.recv(4096):
        received += chunk
    assert received == b"", f"answered: {received[:200]!r}"
    return time.monotonic() - start


def test_half_a_request_line_is_closed_after_the_header_timeout(server):
    url, _ = server
    with _connection(url) as connection:
        connection.sendall(b"GET /api/p/x HT")
        assert HEADER_TIMEOUT_S * 0.9 < _closed_after_s(connection) < HEADER_TIMEOUT_S + 3.0


def _trickled_until_closed_s(connection: socket.socket) -> float:
    """Send a byte of a header every 0.2 s until the server closes the connection; how long that took.
    A close while a byte is on its way comes back as a reset (RST) rather than an end of
    stream: closed all the same."""
    start = time.monotonic()
    connection.settimeout(0.2)
    while time.monotonic() - start < WAIT_S:
        try:
            if connection.recv(4096) == b"":
                break
        except TimeoutError:
            pass
        except ConnectionResetError:
            break
        else:
            continue  # an answer: read on
        try:
            connection.sendall(b"x")
        except (ConnectionResetError, BrokenPipeError):
            break
    return time.monotonic() - start


def test_headers_sent_a_byte_at_a_time_are_closed_too(server):
    url, _ = server
    with _connection(url) as connection:
        connection.sendall(b"GET /docs HTTP/1.1\r\nX-Slow: ")
        assert _trickled_until_closed_s(connection) < HEADER_TIMEOUT_S + 3.0


def test_a_kept_alive_connection_is_timed_again_for_its_next_request(server):
    url, _ = server
    with _connection(url) as connection:
        connection.sendall(b"GET /docs HTTP/1.1\r\nHost: test\r\n\r\n")
        answer = connection.recv(65536)
        assert answer.startswith(b"HTTP/1.1 200")
        connection.sendall(b"GET /docs HTTP/1.1\r\nHost: te")  # the next one never ends
        rest = b""
        start = time.monotonic()
        while chunk := connection.recv(65536):
            rest += chunk
        assert time.monotonic() - start < HEADER_TIMEOUT_S + 3.0


def test_a_slow_but_whole_request_is_answered(server):
    url, _ = server
    with _connection(url) as connection:
        for part in (b"GET /docs HTTP/1.1\r\n", b"Host: test\r\n", b"Connection: close\r\n\r\n"):
            connection.sendall(part)
            time.sleep(HEADER_TIMEOUT_S / 4)
        assert connection.recv(65536).startswith(b"HTTP/1.1 200")
    with urllib.request.urlopen(f"{url}/docs", timeout=WAIT_S) as response:
        assert response.status == 200


def test_serve_says_whether_the_sandbox_is_on(server):
    _, log = server
    assert "sandbox on (the default in development" in log.read_text()
