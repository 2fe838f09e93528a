"""Memory of live sessions: RSS, PSS and USS of each process, with 1 and 8 sessions.

    python benchmarks/session_memory.py [--sessions 1 8] [--scene banana] [--seconds 3]

Starts `pointandgo serve` as its own process, opens N live sessions, each with
an input client and a viewer client (as benchmarks/live_sessions.py does),
and after ``--seconds`` of driving reads /proc/<pid>/smaps_rollup of every
process the server runs: the web server, the fork server that sessions fork
from, and each session. RSS counts every page a process maps, shared or not;
PSS splits each shared page among the processes that share it (the sum of PSS
is what the processes cost the machine); USS counts the pages only that
process has (what closing it gives back).
"""

from __future__ import annotations

import argparse
import asyncio

import numpy as np
from live_sessions import benchmark_server, delete, drive, post, watch  # beside this script
from process_memory import MB, Memory, memory, processes


async def drive_and_measure(server: str, tokens: list[str], seconds: float) -> dict[str, list[Memory]]:
    ws = server.replace("http", "ws", 1)
    drivers = [drive(f"{ws}/ws/sessions/{t}/input", seconds + 1, phase=0.1 * i) for i, t in enumerate(tokens)]
    watchers = [watch(f"{ws}/viewer/{t}", seconds + 1) for t in tokens]
    running = asyncio.gather(*drivers, *watchers)
    await asyncio.sleep(seconds)  # measured while every client is still connected
    measured = {role: [memory(pid) for pid in pids] for role, pids in processes().items()}
    await running
    return measured


def mb(value: float) -> str:
    return f"{value / MB:8.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, nargs="+", default=[1, 8])
    parser.add_argument("--scene", default="banana")
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    print(f"scene {args.scene}, system png, viewer and input clients, measured after {args.seconds} s")
    print(f"{'sessions':>8} {'process':>12} {'RSS MB':>8} {'PSS MB':>8} {'USS MB':>8}")
    with benchmark_server() as server:
        for count in args.sessions:
            body = {"scene": args.scene, "system": "png"}
            tokens = [str(post(f"{server}/api/sessions", body)["token"]) for _ in range(count)]
            measured = asyncio.run(drive_and_measure(server, tokens, args.seconds))
            for token in tokens:
                delete(f"{server}/api/sessions/{token}")
            for role, figures in measured.items():
                label = f"{role}" if len(figures) == 1 else f"{role} (median)"
                row = [np.median([getattr(f, k) for f in figures]) for k in ("rss", "pss", "uss")]
                print(f"{count:>8} {label:>12} {mb(row[0])} {mb(row[1])} {mb(row[2])}")
            total = sum(f.pss for figures in measured.values() for f in figures)
            per_session = (total - sum(f.pss for f in measured["web server"])) / count
            print(f"{count:>8} {'all, PSS':>12} {mb(total)}   ({mb(per_session).strip()} MB a session")
            print(f"{'':>8} {'':>12}    with its share of the fork server)")


if __name__ == "__main__":
    main()
