"""The memory of a running `pointandgo serve` and its processes (psutil).

RSS counts every page a process maps, shared or not; PSS splits each shared
page among the processes that share it (the sum of PSS is what the processes
cost the machine); USS counts the pages only that process has (what ending it
gives back).
"""

from __future__ import annotations

from dataclasses import dataclass

import psutil

MB = 1024 * 1024


@dataclass(frozen=True)
class Memory:
    rss: int
    pss: int
    uss: int  # bytes


def memory(pid: int) -> Memory:
    full = psutil.Process(pid).memory_full_info()
    return Memory(full.rss, full.pss, full.uss)


def processes() -> dict[str, list[int]]:
    """The server's processes by role: web server, fork server, sessions."""
    (server,) = (p for p in psutil.Process().children() if "server.cli serve" in " ".join(p.cmdline()))
    (fork_server,) = (p for p in server.children() if "forkserver" in " ".join(p.cmdline()))
    return {
        "web server": [server.pid],
        "fork server": [fork_server.pid],
        "session": [p.pid for p in fork_server.children()],
    }
