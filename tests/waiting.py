"""Waiting for something a running session, page or process will do."""

import time

import psutil

GONE_WITHIN_S = 10.0
"""A killed server's processes (its fork server, its sessions) see their pipes close and
exit within this [s]."""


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


def all_gone(processes) -> bool:
    """Whether each of ``processes`` (psutil) has exited (a zombie has: only its parent has
    not reaped it)."""
    return all(not p.is_running() or p.status() == psutil.STATUS_ZOMBIE for p in processes)
