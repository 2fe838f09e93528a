"""The memory of a running `pointandgo serve` and its processes, from /proc.

RSS counts every page a process maps, shared or not; PSS splits each shared
page among the processes that share it (the sum of PSS is what the processes
cost the machine); USS counts the pages only that process has (what ending it
gives back).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

MB = 1024 * 1024


@dataclass(frozen=True)
class Memory:
    rss: int
    pss: int
    uss: int  # bytes


def memory(pid: int) -> Memory:
    fields = {}
    for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines()[1:]:
        name, value, *_ = line.split()
        fields[name.rstrip(":")] = int(value) * 1024  # kB
    return Memory(fields["Rss"], fields["Pss"], fields["Private_Clean"] + fields["Private_Dirty"])


def children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:  # it ended meanwhile
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def command_line(pid: int) -> str:
    return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()


def processes() -> dict[str, list[int]]:
    """The server's processes by role: web server, fork server, sessions."""
    (server,) = (p for p in children(os.getpid()) if "server.cli serve" in command_line(p))
    helpers = children(server)
    (fork_server,) = (p for p in helpers if "forkserver" in command_line(p))
    return {"web server": [server], "fork server": [fork_server], "session": children(fork_server)}
