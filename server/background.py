"""`pointandgo serve` in a child process on a free loopback port: for tests, benchmarks
and simulated participants."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

STARTUP_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 10.0
"""A server that has not stopped this long after SIGTERM is killed [s]."""
READY_PATH = "/joystick"
"""A page every server answers, in production too (where /docs is off): once it
answers, the server is up."""


def free_port() -> int:
    """A TCP port on loopback that nothing listens on now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextlib.contextmanager
def running_server(
    *options: str, log: Path | None = None, environment: dict[str, str] | None = None
) -> Iterator[str]:
    """The server's base URL, for as long as the block runs; stopped after it. Its
    log (standard error) goes to ``log`` if given; ``environment`` adds variables
    (POINTANDGO_* settings)."""
    port = free_port()
    with contextlib.ExitStack() as files:
        stderr = files.enter_context(log.open("w")) if log is not None else subprocess.DEVNULL
        process = subprocess.Popen(
            [sys.executable, "-m", "server.cli", "serve", "--port", str(port), *options],
            stdout=subprocess.DEVNULL,
            stderr=stderr,
            env={**os.environ, **(environment or {})},
        )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while True:
            try:
                urllib.request.urlopen(f"{url}{READY_PATH}", timeout=1)
                break
            except OSError:
                if process.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"the server did not start on port {port}") from None
                time.sleep(0.2)
        yield url
    finally:
        process.terminate()
        try:
            process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:  # stuck (a benchmark's overload): not left behind
            process.kill()
            process.wait()
