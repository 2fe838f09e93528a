"""Study trials logging under load: the live figures with logging on and off, and what the log costs.

    python benchmarks/study_logging.py [--sessions 8] [--seconds 10] [--scene cereal] [--postgresql [SERVER]]

This process plays the web server's part: it holds the live sessions (each a
process of its own, with its viser view) and the Recorder, the one writer of
trial logs, on a real database (a SQLite file in a temporary folder, or with
``--postgresql`` a database it creates on that server, migrates to head and
drops at the end). Each session
gets an input client at 60 Hz (the stick alternates between pushed and
neutral every second, as in benchmarks/live_sessions.py, handed to the session
as the input socket hands it: LiveSession.put_input) and a viewer client on
its viser websocket. The same run measures N sessions without logging (sandbox
sessions), then N study trials logging into the database; the live figures
come from the sessions' own state, the logging figures from the Recorder.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import os
import secrets
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import sqlalchemy as sa
import websockets
from live_sessions import live_figures  # beside this script
from sqlmodel import Session

from controllers import JoystickSample
from server.live.session import LiveSession
from server.live.sessions import LiveSessions
from server.live.trial_log import Ticks, TrialEnded, TrialSpec
from server.settings import Settings
from server.simprocess.fork_server import start_fork_server
from server.trials.recorder import Recorder
from study.storage.database import make_engine, upgrade
from study.storage.tables import Participant, Study, Trial

POSTGRESQL_SERVER = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
"""The machine's PostgreSQL (the tests' server: trust authentication on loopback)."""
INPUT_HZ = 60.0
SWITCH_S = 1.0
VISER_PROTOCOL = websockets.Subprotocol("viser-v1.1.1")


class Counted:
    """A trial's listener, as the trial runner is: each batch to the Recorder, counted."""

    def __init__(self, recorder: Recorder) -> None:
        self.recorder = recorder
        self.blob_bytes = 0
        self.batches = 0

    def on_ticks(self, batch: Ticks) -> None:
        self.blob_bytes += len(batch.blob)
        self.batches += 1
        self.recorder.put(batch)

    def on_trial_end(self, ended: TrialEnded) -> None:
        pass


async def drive(session: LiveSession, seconds: float, phase: float) -> None:
    start = time.monotonic()
    while (elapsed := time.monotonic() - start) < seconds:
        pushed = int((elapsed + phase) / SWITCH_S) % 2 == 0
        x, y = (0.3 * math.sin(elapsed), 0.6) if pushed else (0.0, 0.0)
        session.put_input(JoystickSample(x=x, y=y), time.monotonic())
        await asyncio.sleep(1 / INPUT_HZ)


async def watch(port: int, seconds: float) -> None:
    """A viewer: receive the session's scene updates for the run."""
    start = time.monotonic()
    async with websockets.connect(
        f"ws://127.0.0.1:{port}", subprotocols=[VISER_PROTOCOL], max_size=None
    ) as socket:
        while time.monotonic() - start < seconds:
            try:
                await asyncio.wait_for(socket.recv(), timeout=0.5)
            except TimeoutError:
                continue


async def load(sessions: list[LiveSession], seconds: float) -> None:
    viewers = [watch(s.viewer_port, seconds) for s in sessions if s.viewer_port is not None]
    await asyncio.gather(*(drive(s, seconds, phase=i * 0.13) for i, s in enumerate(sessions)), *viewers)


def trials(engine: sa.Engine, count: int, scene: str) -> list[int]:
    """``count`` running trials, each of a participant of its own (one running trial each)."""
    with Session(engine) as session:
        study = Study(
            name="benchmark", preset="benchmark", preset_version="0", protocol={}, settings={}, seed=0
        )
        session.add(study)
        session.flush()
        assert study.id is not None
        rows = []
        for i in range(count):
            participant = Participant(
                study_id=study.id,
                preset_version="0",
                code=f"B{i:02d}",
                token=f"benchmark-{time.monotonic_ns()}-{i}",
                slot=i,
                system_order=["png"],
                task_order=[scene],
            )
            session.add(participant)
            session.flush()
            assert participant.id is not None
            trial = Trial(
                participant_id=participant.id,
                preset_version="0",
                step_key="b1-trial-1",
                block=1,
                system="png",
                task=scene,
                kind="recorded",
                index=1,
                seed=i,
                modes=["translation", "rotation"],
                settings={},
            )
            session.add(trial)
            rows.append(trial)
        session.commit()
        return [int(row.id) for row in rows if row.id is not None]


def run(
    settings: Settings, count: int, scene: str, seconds: float, logged: tuple[sa.Engine, Recorder] | None
) -> dict[str, Any]:
    began = time.monotonic()  # trials start as their sessions do
    live = LiveSessions(settings)
    listeners: list[Counted] = []
    trial_ids = trials(logged[0], count, scene) if logged else [None] * count
    made: list[LiveSession] = []
    for i, trial_id in enumerate(trial_ids):
        if logged is None or trial_id is None:
            made.append(live.create(scene, "png", seed=i))
            continue
        listeners.append(Counted(logged[1]))
        spec = TrialSpec(trial_id, seed=i, noise=True, time_limit_s=None)
        made.append(live.create(scene, "png", trial=spec, listener=listeners[-1]))
    processes = [psutil.Process(s.pid) for s in made]
    web = psutil.Process()
    t0, cpu0, web0, wall0 = _simulated_s(made), _cpu_s(processes), _cpu_s([web]), time.monotonic()
    asyncio.run(load(made, seconds))
    t1, cpu1, web1, wall1 = _simulated_s(made), _cpu_s(processes), _cpu_s([web]), time.monotonic()
    states = [s.state() for s in made]
    live.close_all()
    result: dict[str, Any] = live_figures(states) | {
        "session_cpu_ms_per_s": 1e3 * (cpu1 - cpu0) / (t1 - t0),
        "web_cpu": (web1 - web0) / (wall1 - wall0),
    }
    if logged is not None:
        recorder = logged[1]
        flushed = recorder.flush(30.0)
        trial_s = sum(float(s["t"]) for s in states)
        result |= {
            "flushed": flushed,
            "failed": len(recorder.failed),
            "bytes_per_trial_s": sum(lst.blob_bytes for lst in listeners) / trial_s,
            "commit_ms_per_trial_s": 1e3 * sum(recorder.commit_s) / trial_s,
            "commit_ms_p50": 1e3 * float(np.median(recorder.commit_s)),
            "commit_ms_max": 1e3 * max(recorder.commit_s),
            "writer_busy": sum(recorder.commit_s) / (time.monotonic() - began),
            "delay_s_max": max(recorder.delay_s),
            "batches": sum(lst.batches for lst in listeners),
        }
    return result


def _cpu_s(processes: list[psutil.Process]) -> float:
    """CPU time (user + system, all threads) the processes have used so far [s]."""
    return sum(sum(p.cpu_times()[:2]) for p in processes)


def _simulated_s(sessions: list[LiveSession]) -> float:
    """Simulated time the sessions have run so far, summed [s]."""
    return sum(float(s.state()["t"]) for s in sessions)


@contextlib.contextmanager
def database(postgresql: str | None) -> Iterator[str]:
    """The URL of a fresh study database at head, removed after the block."""
    if postgresql is None:
        with tempfile.TemporaryDirectory(prefix="pointandgo-bench-") as folder:
            url = f"sqlite:///{Path(folder) / 'study.db'}"
            upgrade(url)
            yield url
        return
    server = sa.create_engine(postgresql, isolation_level="AUTOCOMMIT")
    name = f"pointandgo_bench_{secrets.token_hex(4)}"
    with server.connect() as connection:
        connection.execute(sa.text(f'CREATE DATABASE "{name}"'))
    try:
        url = sa.make_url(postgresql).set(database=name).render_as_string(hide_password=False)
        upgrade(url)
        yield url
    finally:
        with server.connect() as connection:
            connection.execute(sa.text(f'DROP DATABASE "{name}" WITH (FORCE)'))
        server.dispose()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rounds", type=int, default=2, help="rounds of logging off, then on")
    parser.add_argument("--scene", default="cereal")
    parser.add_argument(
        "--postgresql",
        nargs="?",
        const=POSTGRESQL_SERVER,
        help=f"log into a database made on this PostgreSQL server [{POSTGRESQL_SERVER}] instead of SQLite",
    )
    args = parser.parse_args()
    start_fork_server()
    settings = Settings(viewer=True, max_sessions=max(8, args.sessions))
    rows: list[tuple[str, dict[str, Any]]] = []
    load_before = os.getloadavg()[0]
    with database(args.postgresql) as url:
        engine = make_engine(url)
        print(
            f"{args.sessions} sessions, scene {args.scene}, system png, {args.seconds} s per run,"
            f" {args.rounds} rounds of logging off then on, database {engine.url}"
        )
        warm_up = LiveSessions(settings)
        warm_up.create(args.scene, "png")
        warm_up.close_all()
        for _ in range(args.rounds):
            rows.append(("off", run(settings, args.sessions, args.scene, args.seconds, None)))
            recorder = Recorder(engine)
            rows.append(("on", run(settings, args.sessions, args.scene, args.seconds, (engine, recorder))))
            recorder.close()
        engine.dispose()
    print(
        f"{'logging':>8} {'min RTF':>8} {'slips':>5} {'tick p50 ms':>11} {'tick p95 ms':>11}"
        f" {'in->view p50 ms':>15} {'p95 ms':>7} {'session CPU ms/s':>16} {'web CPU %':>9}"
    )
    for name, r in rows:
        print(
            f"{name:>8} {r['rtf_min']:>8.3f} {r['slips']:>5} {r['tick_ms_p50']:>11.3f}"
            f" {r['tick_ms_p95']:>11.3f} {r['latency_ms_p50']:>15.1f} {r['latency_ms_p95']:>7.1f}"
            f" {r['session_cpu_ms_per_s']:>16.1f} {100 * r['web_cpu']:>9.1f}"
        )
    for on in (r for name, r in rows if name == "on"):
        print(
            f"logging: {on['bytes_per_trial_s'] / 1024:.2f} KiB per second of trial"
            f" ({on['batches']} batches);"
            f" database writes {on['commit_ms_per_trial_s']:.2f} ms per second of trial"
            f" (commit p50 {on['commit_ms_p50']:.1f} ms, max {on['commit_ms_max']:.1f} ms;"
            f" the writer busy {100 * on['writer_busy']:.1f} % of the wall time);"
            f" tick to database at most {on['delay_s_max']:.3f} s;"
            f" flushed {on['flushed']}, failed {on['failed']}"
        )
    print("session CPU ms/s: a session process's CPU time per second of its simulated time (mean)")
    print(
        "web CPU %: this process's CPU time per wall second (input, pipes, Recorder, and the viewer clients)"
    )
    print(f"the machine's 1-minute load average before the run: {load_before:.2f} (2 cores)")


if __name__ == "__main__":
    main()
