"""Live sessions under load: real-time factor, tick cost, input-to-view latency, bytes streamed.

    python benchmarks/live_sessions.py [--sessions 1 4 8] [--seconds 8] [--scene cereal]

Starts `pointandgo serve` as its own process and one warm-up session (the
first after start-up waits for the fork server's imports, about 0.8 s), then
for each count N opens N live sessions, each a process of its own, timed as
it is created. Each gets a synthetic input client on the real input
websocket (60 Hz; the stick alternates between pushed and neutral every
second, so each change is one latency sample) and a viewer client on the
relayed viser websocket that counts the bytes and messages it receives. Everything is
measured by the server (its state endpoint) except the bytes, which the
viewer clients count after their first second (the initial scene), and each
session process's memory, read from /proc a second before the run ends, and
the CPU the web server and each session use while driven (psutil), from the
first second to a second before the end.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from typing import Any

import numpy as np
import psutil
import websockets
from process_memory import MB, Memory, memory, processes  # beside this script

from server.background import running_server


def live_figures(states: list[dict[str, Any]]) -> dict[str, float]:
    """Sessions' own figures from their states: the lowest real-time factor, slips,
    tick cost and input-to-view latency (median of medians, worst p95) [ms]."""
    latencies = [s["input_to_view_ms"] for s in states if s["input_to_view_ms"]]
    return {
        "rtf_min": min(float(s["real_time_factor"]) for s in states),
        "slips": sum(int(s["slips"]) for s in states),
        "tick_ms_p50": float(np.median([s["tick_cost_ms"]["p50"] for s in states])),
        "tick_ms_p95": float(max(s["tick_cost_ms"]["p95"] for s in states)),
        "latency_ms_p50": float(np.median([lat["p50"] for lat in latencies])) if latencies else math.nan,
        "latency_ms_p95": float(max(lat["p95"] for lat in latencies)) if latencies else math.nan,
    }


@contextlib.contextmanager
def benchmark_server() -> Iterator[str]:
    """`pointandgo serve` on a study database of its own in a temporary folder (never
    the default under ./data), for as long as the block runs; its base URL. Its sandbox
    takes as many sessions from this one address as the runs open (16 places, half
    the sandbox's; a server's default is 2 an address)."""
    with tempfile.TemporaryDirectory(prefix="pointandgo-bench-") as folder:
        environment = {
            "POINTANDGO_DATABASE_URL": f"sqlite:///{folder}/study.db",
            "POINTANDGO_MAX_SESSIONS": "32",
            "POINTANDGO_SANDBOX_SESSIONS_PER_ADDRESS": "16",
        }
        with running_server(environment=environment) as server:
            yield server


INPUT_HZ = 60.0
SWITCH_S = 1.0
WARMUP_S = 1.0
VISER_PROTOCOL = websockets.Subprotocol("viser-v1.1.1")


def post(url: str, body: dict[str, Any]) -> dict[str, Any]:
    request = urllib.request.Request(url, json.dumps(body).encode(), {"content-type": "application/json"})
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.loads(response.read())


def get(url: str) -> dict[str, Any]:
    with urllib.request.urlopen(url, timeout=30) as response:
        return json.loads(response.read())


def delete(url: str) -> None:
    urllib.request.urlopen(urllib.request.Request(url, method="DELETE"), timeout=30)


async def drive(ws_url: str, seconds: float, phase: float) -> None:
    async with websockets.connect(ws_url) as socket:
        start = time.monotonic()
        while (elapsed := time.monotonic() - start) < seconds:
            pushed = int((elapsed + phase) / SWITCH_S) % 2 == 0
            axes = [0.3 * math.sin(elapsed), 0.6, 0.0] if pushed else [0.0, 0.0, 0.0]
            await socket.send(json.dumps({"type": "input", "axes": axes}))
            await asyncio.sleep(1 / INPUT_HZ)


async def watch(ws_url: str, seconds: float) -> tuple[float, float]:
    """Bytes and websocket messages (viser sends a frame's updates as one) per second,
    received after the warm-up."""
    received, messages, start = 0, 0, time.monotonic()
    async with websockets.connect(ws_url, subprotocols=[VISER_PROTOCOL], max_size=None) as socket:
        while time.monotonic() - start < seconds:
            try:
                message = await asyncio.wait_for(socket.recv(), timeout=0.5)
            except TimeoutError:
                continue
            if time.monotonic() - start > WARMUP_S:
                received += len(message)
                messages += 1
    return received / (seconds - WARMUP_S), messages / (seconds - WARMUP_S)


def cpu_s(pid: int) -> float:
    """CPU time a process has used so far, user and system [s]."""
    times = psutil.Process(pid).cpu_times()
    return float(times.user + times.system)


async def load(
    server: str, tokens: list[str], seconds: float
) -> tuple[list[tuple[float, float]], list[Memory], dict[str, float]]:
    """What each viewer received, each session's memory near the end of the run, and the
    CPU the web server and the sessions (median) used while driven [% of a core]."""
    ws = server.replace("http", "ws", 1)
    drivers = [drive(f"{ws}/ws/sessions/{t}/input", seconds, phase=i * 0.13) for i, t in enumerate(tokens)]
    watchers = [watch(f"{ws}/viewer/{t}", seconds) for t in tokens]
    running = asyncio.gather(*drivers, *watchers)
    roles = processes()
    pids = [*roles["web server"], *roles["session"]]
    await asyncio.sleep(WARMUP_S)
    begun_s, used_s = time.monotonic(), [cpu_s(pid) for pid in pids]
    await asyncio.sleep(seconds - 1.0 - WARMUP_S)
    elapsed_s = time.monotonic() - begun_s
    percent = [100 * (cpu_s(pid) - used) / elapsed_s for pid, used in zip(pids, used_s, strict=True)]
    cpu = {"web_cpu": percent[0], "session_cpu": float(np.median(percent[1:]))}
    sessions = [memory(pid) for pid in processes()["session"]]
    results = await running
    return [r for r in results if r is not None], sessions, cpu


def run(server: str, count: int, scene: str, seconds: float) -> dict[str, float]:
    tokens, start_s = [], []
    for i in range(count):
        begun = time.monotonic()
        tokens.append(
            str(post(f"{server}/api/sessions", {"scene": scene, "system": "png", "seed": i})["token"])
        )
        start_s.append(time.monotonic() - begun)
    streamed, memories, cpu = asyncio.run(load(server, tokens, seconds))
    states = [get(f"{server}/api/sessions/{t}/state") for t in tokens]
    for token in tokens:
        delete(f"{server}/api/sessions/{token}")
    return {
        "start_ms": 1e3 * float(np.median(start_s)),
        **live_figures(states),
        "kb_per_s": float(np.mean([b for b, _ in streamed])) / 1024,
        "frames_per_s": float(np.mean([m for _, m in streamed])),
        "bytes_per_frame": sum(b for b, _ in streamed) / sum(m for _, m in streamed),
        "pss_mb": float(np.median([m.pss for m in memories])) / MB,
        "uss_mb": float(np.median([m.uss for m in memories])) / MB,
        **cpu,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, nargs="+", default=[1, 4, 8])
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--scene", default="cereal")
    args = parser.parse_args()
    print(f"scene {args.scene}, system png, {args.seconds} s per run, `pointandgo serve` in its own process")
    header = (
        f"{'sessions':>8} {'start ms':>8} {'min RTF':>8} {'slips':>5} {'tick p50 ms':>11} {'tick p95 ms':>11}"
    )
    header += f" {'in->view p50 ms':>15} {'p95 ms':>7} {'KB/s/client':>11} {'frames/s':>8} {'B/frame':>8}"
    header += f" {'PSS MB':>6} {'USS MB':>6} {'web CPU %':>9} {'session CPU %':>13}"
    print(header)
    with benchmark_server() as server:
        warm_up = post(f"{server}/api/sessions", {"scene": args.scene, "system": "png"})["token"]
        delete(f"{server}/api/sessions/{warm_up}")
        for count in args.sessions:
            r = run(server, count, args.scene, args.seconds)
            ticks = f"{r['tick_ms_p50']:>11.3f} {r['tick_ms_p95']:>11.3f}"
            latency = f"{r['latency_ms_p50']:>15.1f} {r['latency_ms_p95']:>7.1f}"
            streamed = f"{r['kb_per_s']:>11.1f} {r['frames_per_s']:>8.1f} {r['bytes_per_frame']:>8.0f}"
            started = f"{count:>8} {r['start_ms']:>8.0f} {r['rtf_min']:>8.3f} {r['slips']:>5}"
            memory_mb = f"{r['pss_mb']:>6.1f} {r['uss_mb']:>6.1f}"
            cpu = f"{r['web_cpu']:>9.1f} {r['session_cpu']:>13.1f}"
            print(f"{started} {ticks} {latency} {streamed} {memory_mb} {cpu}")
    print("start ms: median time to create a session (its process), over the run's sessions")
    print("frames/s and B/frame: websocket messages from viser per viewer (one per display frame)")
    print("PSS, USS: a session process's memory, median over the sessions (benchmarks/process_memory.py)")
    print("CPU %: of a core, while driven: the web server's, and a session's (median over the sessions)")


if __name__ == "__main__":
    main()
