"""The fork server every simulation process is started from (live sessions and replays).

Sessions fork from a server process that has imported the heavy modules once;
forking the web server itself is unsafe (its threads) and spawning is slow. Memory a
session shares with the fork server costs once, not per session.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.forkserver
import sys
import threading
import types
from collections.abc import Iterator

PROCESSES = multiprocessing.get_context("forkserver")
"""Where every session's process (and a replay's, server/playback) is started from."""
FORK_SERVER_PRELOAD = [
    "server.live.loop",
    "server.live.session_process",
    "server.live.warm_scenes",
    "rich.console",
    "rich.panel",
    "rich.table",
    "rich._emoji_codes",
]
"""What the fork server imports once for every process: the session loop (MuJoCo,
pinocchio, the controllers, viser, the viewer), what runs it on its pipe, and every
scene's meshes for the view (warm_scenes). viser
imports rich (for its banner) only as its server starts, which cost each session 6 MB
of its own (benchmarks/session_memory.py), so rich is imported here too."""
PROCESSES.set_forkserver_preload(FORK_SERVER_PRELOAD)


_MAIN_SWAP = threading.Lock()
_NO_MAIN = types.ModuleType("__main__")
"""A main module with neither a name to import nor a file to run."""


@contextlib.contextmanager
def no_main_module() -> Iterator[None]:
    """While a session's process is started, hide the main module from multiprocessing.

    multiprocessing prepares every child to unpickle what the main module defines: it
    runs the main module again in the child (as ``__mp_main__``), after the fork. A
    session needs nothing from it (its function and everything it is given live in
    importable modules), and the main is the command line (`pointandgo serve`, the
    script or ``python -m server.cli``). When it imported every command's modules (the
    study's database, SQLAlchemy, alembic, typer: some 320), each session paid for them
    in its own memory, and with its own garbage collections touching,
    and so copying, the pages it shared with the fork server: 80 MB of its own, not
    25, and 1 s to start, not 0.4 (benchmarks/live_sessions.py, 8 cereal sessions)."""
    with _MAIN_SWAP:
        main = sys.modules["__main__"]
        sys.modules["__main__"] = _NO_MAIN
        try:
            yield
        finally:
            sys.modules["__main__"] = main


def start_fork_server() -> None:
    """Start the process that sessions fork from, without waiting for it: it imports
    MuJoCo, pinocchio and viser (about a second) while the server starts, so the
    first participant's session starts as fast as the others (0.1 to 0.2 s)."""
    multiprocessing.forkserver.ensure_running()
