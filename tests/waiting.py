"""Waiting for something a running session or page will do."""

import time


def until(condition, timeout_s=3.0, poll_s=0.01):
    """The first truthy value of ``condition()``, polled every ``poll_s``; fails the
    test (AssertionError) if none comes within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(poll_s)
    raise AssertionError(f"timed out after {timeout_s} s")
