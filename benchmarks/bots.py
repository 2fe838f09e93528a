"""Simulated participants at once: N `pointandgo bot --view` processes through a
shortened study against a real `pointandgo serve` on PostgreSQL.

    python benchmarks/bots.py [--bots 1 4 8 16] [--scene cereal] [--limit 30] [--systems cartesian png]

Each count is a study of its own on a throwaway PostgreSQL database (made on the
machine's server at 127.0.0.1:5432 and dropped after; ``--database-url`` takes
another): N participants, each a bot in a process of its own, doing the whole flow
with a tutorial and one recorded trial per system of ``--systems`` on ``--scene``,
its trials ending at ``--limit`` seconds (or on success). The first count is best 1:
its session's CPU is the solo figures below.

Measured:

- by the server (GET /api/admin/live-sessions, logged in, every half second): each
  trial session's lowest real-time factor, its tick cost's p95, its input-to-view
  latency p50 / p95 (server side: an input's arrival to the view's frame that shows
  it);
- at the bots' views: frames a second and bytes a frame (each bot's recorded trials);
- by the bots: the participant API's time to answer (p95 over every request);
- with psutil: the CPU each session process and the web server used while the trials ran;
- afterwards, in the database: each bot's trials, answers and ranking against what
  it says it did, and each ended trial's ticks against its duration x 100 Hz;
- errors: bots that stopped with an error, tracebacks in the server's log.

The bounds, measured in the same run: the physics-bound count is the cores over one
session's physics share (a scene's step time, timed here before the bots start,
times the steps a second of simulated time); the CPU-bound count is the cores over
what one session costs when it runs alone (its process and the web server's CPU,
from the first count). "Held" counts the bots each of whose sessions (one at a time:
the free practices and the trials) kept a real-time factor of 0.99 or more.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import secrets
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import sqlalchemy as sa
from scene_step import time_steps  # beside this script
from sqlmodel import Session, col, select
from study_logging import POSTGRESQL_SERVER, database

from controllers import SYSTEM_NAMES
from scenes import make_scene
from server.background import running_server
from server.bot.admin import AdminApi
from study.accounts.experimenters import create_experimenter
from study.participants.enrolment import create_study
from study.protocol.presets import Preset, load_preset_file
from study.storage.database import make_engine, upgrade
from study.storage.tables import Participant, Ranking, Response, TickBatch, Trial

QUICK_PILOT = Path(__file__).parents[1] / "docs" / "examples" / "quick-pilot.toml"
CONTROL_HZ = 100.0
HELD_RTF = 0.99
STEPS_PER_S = 500
"""The physics' steps a second of simulated time (2 ms each)."""
POLL_S = 0.5
ADMIN = "bench"
CORES = os.cpu_count() or 1
MODES_OF = {"scl": ["scl"]}
"""A system's modes in the protocol (the others: translation and rotation)."""


@contextlib.contextmanager
def _database(url: str | None) -> Iterator[str]:
    """``url`` migrated to head, or a throwaway PostgreSQL database (study_logging.py's)."""
    if url is None:
        with database(POSTGRESQL_SERVER) as made:
            yield made
        return
    upgrade(url)
    yield url


def preset(scene: str, systems: list[str], limit_s: float) -> Preset:
    """The quick pilot (docs/examples/quick-pilot.toml) on ``scene`` with ``systems`` (a
    tutorial and one recorded trial each, the questionnaires, the ranking if two or
    more), each trial's limit ``limit_s``."""
    protocol = load_preset_file(QUICK_PILOT).protocol()
    protocol["settings"] = {**protocol["settings"], "trial_time_limit_s": limit_s}
    protocol["systems"] = [
        {"name": name, "modes": MODES_OF.get(name, ["translation", "rotation"])} for name in systems
    ]
    protocol["tasks"] = [{"scene": scene}]
    protocol["title"] = f"Load: {scene}"
    protocol["final"] = protocol["final"] if len(systems) > 1 else None
    return Preset.from_protocol(protocol)


def enrol(database_url: str, protocol: Preset, count: int) -> list[str]:
    """The tokens of ``count`` participants of a new (demo) study of ``protocol``."""
    engine = make_engine(database_url)
    with Session(engine) as db:
        _, enrolled = create_study(
            db,
            protocol,
            count,
            contact="nobody: the benchmark's participants are simulated",
            known_systems=SYSTEM_NAMES,
            seed=count,
            demo=True,
        )
        tokens = [p.token for p in enrolled]
    engine.dispose()
    return tokens


def physics_share(scene: str) -> float:
    """The fraction of a core one session's physics takes at real time: the scene's step
    with the arm moving (scene_step.py's figure, the slower of its two) times the steps a
    second."""
    return time_steps(make_scene(scene), steps=2000, swing=True) * STEPS_PER_S


@dataclass
class Watched:
    """What the server said of one trial's session, and the CPU its process used."""

    rtf_min: float = math.inf
    rtf_min_t: float = math.nan
    """The trial's time at the lowest real-time factor [s]."""
    tick_p95_ms: float = 0.0
    view_p50_ms: float | None = None
    view_p95_ms: float = 0.0
    cpu: list[tuple[float, float]] = field(default_factory=list)
    """(wall time, process CPU time) samples [s]."""

    def take(self, state: dict[str, Any]) -> None:
        rtf = state["real_time_factor"]
        if state["started"] and rtf is not None and state["t"] > 1.0 and rtf < self.rtf_min:
            self.rtf_min, self.rtf_min_t = float(rtf), float(state["t"])
        if state["tick_cost_ms"]:
            self.tick_p95_ms = max(self.tick_p95_ms, float(state["tick_cost_ms"]["p95"]))
        if state["input_to_view_ms"]:
            self.view_p50_ms = float(state["input_to_view_ms"]["p50"])  # the latest: over its recent samples
            self.view_p95_ms = max(self.view_p95_ms, float(state["input_to_view_ms"]["p95"]))

    @property
    def cpu_share(self) -> float | None:
        if len(self.cpu) < 3:
            return None
        (t0, c0), (t1, c1) = self.cpu[1], self.cpu[-1]  # the first sample is the start-up
        return (c1 - c0) / (t1 - t0) if t1 > t0 else None


def cpu_time(pid: int) -> float | None:
    try:
        times = psutil.Process(pid).cpu_times()
    except psutil.Error:
        return None
    return float(times.user + times.system)


@dataclass
class Watch:
    """What the poller saw: each trial's session, the web server's CPU share over each
    poll while a trial ran, and each bot process's CPU samples."""

    trials: dict[int, Watched] = field(default_factory=dict)
    web: list[float] = field(default_factory=list)
    bots: dict[int, list[tuple[float, float]]] = field(default_factory=dict)

    def bot_shares(self) -> list[float]:
        """Each bot's CPU over its run, from its first sample to its last [fraction of a core]."""
        shares = []
        for samples in self.bots.values():
            (t0, c0), (t1, c1) = samples[0], samples[-1]
            if t1 > t0:
                shares.append((c1 - c0) / (t1 - t0))
        return shares


def watch(admin: AdminApi, server_pid: int, bot_pids: list[int], stop: threading.Event) -> Watch:
    """Poll the server's live sessions and the bots' processes until ``stop``."""
    seen = Watch()
    last = (time.monotonic(), cpu_time(server_pid) or 0.0)
    while not stop.wait(POLL_S):
        try:
            sessions = [s for s in admin.live_sessions() if s["trial_id"] is not None]
        except OSError as error:  # the server too slow to answer within the time-out: a gap
            print(f"     the live sessions were not read: {error}", flush=True)
            continue
        now = time.monotonic()
        for state in sessions:
            one = seen.trials.setdefault(state["trial_id"], Watched())
            one.take(state)
            used = cpu_time(state["pid"])
            if used is not None:
                one.cpu.append((now, used))
        for pid in bot_pids:
            if (used := cpu_time(pid)) is not None:
                seen.bots.setdefault(pid, []).append((now, used))
        web_cpu = cpu_time(server_pid) or 0.0
        if sessions:
            seen.web.append((web_cpu - last[1]) / (now - last[0]))
        last = (now, web_cpu)
    return seen


def start_bots(url: str, tokens: list[str], out: Path) -> list[subprocess.Popen[str]]:
    """Each participant's bot (``--view``), a process of its own, all at once."""
    bots = []
    for i, token in enumerate(tokens):
        command = [sys.executable, "-m", "server.cli", "bot", f"{url}/p/{token}", "--view", "--json"]
        log = (out / f"bot-{i}.err").open("w")
        bots.append(
            subprocess.Popen([*command, "--seed", str(i)], stdout=subprocess.PIPE, stderr=log, text=True)
        )
    return bots


def finished(bots: list[subprocess.Popen[str]]) -> list[tuple[int, list[dict[str, Any]]]]:
    """Each bot's exit code and lines, once it has finished."""
    results = []
    for bot in bots:
        stdout, _ = bot.communicate(timeout=1800)
        results.append((bot.returncode, [json.loads(line) for line in stdout.splitlines()]))
    return results


def stored_as_done(
    database_url: str, tokens: list[str], results: list[tuple[int, list[dict[str, Any]]]]
) -> list[str]:
    """What the database holds that differs from what the bots did (empty: nothing)."""
    problems = []
    engine = make_engine(database_url)
    with Session(engine) as db:
        for token, (exit_code, lines) in zip(tokens, results, strict=True):
            participant = db.exec(select(Participant).where(col(Participant.token) == token)).one()
            code = participant.code
            rows = db.exec(select(Trial).where(col(Trial.participant_id) == participant.id))
            trials = {int(t.id): t for t in rows if t.id is not None}
            driven = [line for line in lines if "trial" in line]
            reported = {line["trial"] for line in driven}
            # a bot that stopped on an error had a trial under way that it never reported
            unreported = set(trials) - reported
            if not reported <= set(trials) or len(unreported) > (1 if exit_code else 0):
                problems.append(
                    f"{code}: trials {sorted(trials)} stored, the bot ran {[x['trial'] for x in driven]}"
                )
            for line in driven:
                trial = trials.get(line["trial"])
                if trial is None or trial.outcome == "running":
                    continue
                if line["outcome"] not in ("tried", trial.outcome):
                    problems.append(
                        f"{code}: trial {trial.id} {trial.outcome}, the bot saw {line['outcome']}"
                    )
                stored = db.exec(
                    select(sa.func.coalesce(sa.func.sum(TickBatch.n_ticks), 0)).where(
                        col(TickBatch.trial_id) == trial.id
                    )
                ).one()
                if trial.completion_time_s is not None:
                    expected = round(trial.completion_time_s * CONTROL_HZ) + 1
                    if not stored == trial.ticks == expected:
                        problems.append(f"{code}: trial {trial.id} {stored} ticks stored, {expected} run")
            answered = {line["step"]: line["answers"] for line in lines if "answers" in line}
            responses = {
                r.step_key: r.answers
                for r in db.exec(select(Response).where(col(Response.participant_id) == participant.id))
            }
            sent = {k: v for k, v in answered.items() if k == "about-you" or k.endswith(("-tlx", "-likert"))}
            if _given(responses) != _given(sent):
                problems.append(f"{code}: answers stored differ from those sent")
            rankings = db.exec(select(Ranking).where(col(Ranking.participant_id) == participant.id)).all()
            if "ranking" in answered and len(rankings) != 1:
                problems.append(f"{code}: {len(rankings)} rankings stored")
    engine.dispose()
    return problems


def held(lines: list[dict[str, Any]], watched: dict[int, Watched]) -> bool:
    """Whether every session of a bot's trials (its free practices too) kept real time."""
    runs = [watched[line["trial"]] for line in lines if "trial" in line and line["trial"] in watched]
    return bool(runs) and all(w.rtf_min >= HELD_RTF for w in runs if math.isfinite(w.rtf_min))


def _given(answers: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Each step's answers without those left out (stored as null: an optional question)."""
    return {step: {k: v for k, v in given.items() if v is not None} for step, given in answers.items()}


def one_count(
    url: str, database_url: str, admin: AdminApi, count: int, args: argparse.Namespace, out: Path
) -> dict[str, Any]:
    tokens = enrol(database_url, preset(args.scene, args.systems, args.limit), count)
    (server,) = (p for p in psutil.Process().children() if "server.cli serve" in " ".join(p.cmdline()))
    stop = threading.Event()
    bots = start_bots(url, tokens, out)
    seen: list[Watch] = []
    poller = threading.Thread(
        target=lambda: seen.append(watch(admin, server.pid, [b.pid for b in bots], stop))
    )
    poller.start()
    try:
        results = finished(bots)
    finally:
        stop.set()
        poller.join()
    (watched_all,) = seen
    watched = watched_all.trials
    recorded = [
        line
        for _, lines in results
        for line in lines
        if line.get("kind") == "trial" and line.get("outcome") != "tried"
    ]
    fps = [line["view_fps"] for line in recorded if line.get("view_fps")]
    per_frame = [line["view_bytes"] / line["frames"] for line in recorded if line.get("frames")]
    api_p95 = [
        lines[-1]["api_ms"]["p95"] for _, lines in results if lines and "p95" in lines[-1].get("api_ms", {})
    ]
    errors = [
        lines[-1].get("error", "no line") if lines else "no line" for code, lines in results if code != 0
    ]
    shares = [w.cpu_share for w in watched.values() if w.cpu_share is not None]
    stored = stored_as_done(database_url, tokens, results)
    in_trial = [w for w in watched.values() if math.isfinite(w.rtf_min)]
    return {
        "bots": count,
        "sessions": len(in_trial),
        "held": sum(held(lines, watched) for _, lines in results),
        "rtf_min": min((w.rtf_min for w in in_trial), default=math.nan),
        "tick_p95_ms": max((w.tick_p95_ms for w in in_trial), default=math.nan),
        "view_p50_ms": float(
            np.median([w.view_p50_ms for w in in_trial if w.view_p50_ms is not None] or [math.nan])
        ),
        "view_p95_ms": max((w.view_p95_ms for w in in_trial), default=math.nan),
        "fps": float(np.median(fps)) if fps else math.nan,
        "bytes_per_frame": float(np.median(per_frame)) if per_frame else math.nan,
        "api_p95_ms": max(api_p95, default=math.nan),
        "session_cpu": float(np.median(shares)) if shares else math.nan,
        "web_cpu": float(np.median(watched_all.web)) if watched_all.web else math.nan,
        "errors": errors,
        "stored": stored,
        "watched": watched,
        "session_percent": 100 * float(np.median(shares)) if shares else math.nan,
        "web_percent": 100 * float(np.median(watched_all.web)) if watched_all.web else math.nan,
        "bot_percent": 100 * float(np.median(bot_shares))
        if (bot_shares := watched_all.bot_shares())
        else math.nan,
        "error_count": len(errors),
        "stored_check": "ok" if not stored else len(stored),
        "successes": sum(line["outcome"] == "success" for line in recorded),
        "trials": len(recorded),
    }


COLUMNS = (
    ("bots", "bots", "{:>4}"),
    ("held", "held", "{:>4}"),
    ("min RTF", "rtf_min", "{:>7.3f}"),
    ("tick p95", "tick_p95_ms", "{:>8.2f}"),
    ("in->view p50", "view_p50_ms", "{:>12.1f}"),
    ("p95", "view_p95_ms", "{:>6.1f}"),
    ("fps", "fps", "{:>5.1f}"),
    ("B/frame", "bytes_per_frame", "{:>7.0f}"),
    ("API p95", "api_p95_ms", "{:>7.1f}"),
    ("session %", "session_percent", "{:>9.1f}"),
    ("web %", "web_percent", "{:>6.1f}"),
    ("bot %", "bot_percent", "{:>6.1f}"),
    ("errors", "error_count", "{:>6}"),
    ("stored", "stored_check", "{:>6}"),
    ("ratio", "ratio", "{:>5.2f}"),
)
"""The table's columns: heading, figure, format."""
NOTES = (
    "held: bots whose every session kept a real-time factor >= 0.99 (server side, each half second)",
    "ratio: held / the physics-bound count (cores / one session's physics share)",
    "in->view: an input's arrival to the frame that shows it, server side [ms]",
    "fps, B/frame: at the bots' views (median over their recorded trials); API p95: the worst bot's [ms]",
    "session %, web %: of a core, a trial session's process (median) and the web server's, while trials ran",
    "bot %: of a core, a bot's process (median), over its whole visit (the bots run on the same machine)",
)


def row(figures: dict[str, Any]) -> str:
    return " ".join(fmt.format(figures[key]) for _, key, fmt in COLUMNS)


def header() -> str:
    return " ".join(f"{{:>{len(fmt.format(0))}}}".format(name) for name, _, fmt in COLUMNS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bots", type=int, nargs="+", default=[1, 4, 8, 16])
    parser.add_argument("--scene", default="cereal")
    parser.add_argument("--systems", nargs="+", default=["cartesian", "png"], choices=SYSTEM_NAMES)
    parser.add_argument("--limit", type=float, default=30.0, help="each trial's time limit [s]")
    parser.add_argument("--database-url", help="a database to use (default: a throwaway PostgreSQL one)")
    parser.add_argument("--details", action="store_true", help="print each session's figures too")
    args = parser.parse_args()
    share = physics_share(args.scene)
    physics_bound = CORES / share
    print(f"scene {args.scene}, systems {' '.join(args.systems)}, {args.limit:.0f} s limit, {CORES} cores")
    print(f"one session's physics: {100 * share:.2f} % of a core; physics-bound count {physics_bound:.0f}")
    print(header())
    password = secrets.token_urlsafe(16)
    solo: float | None = None
    failures = 0
    with _database(args.database_url) as database_url, tempfile.TemporaryDirectory() as folder:
        engine = make_engine(database_url)
        with Session(engine) as db:
            create_experimenter(db, ADMIN, password, actor="cli:benchmark")
        engine.dispose()
        log = Path(folder) / "server.log"
        environment = {"POINTANDGO_DATABASE_URL": database_url, "POINTANDGO_MAX_SESSIONS": "64"}
        with running_server(log=log, environment=environment) as url:
            admin = AdminApi(url, ADMIN, password)
            for count in args.bots:
                r = one_count(url, database_url, admin, count, args, Path(folder))
                if solo is None and count == 1:
                    solo = r["session_cpu"] + r["web_cpu"]
                print(row(r | {"ratio": r["held"] / physics_bound}), flush=True)
                failures += len(r["errors"]) + len(r["stored"])
                for problem in [*r["errors"], *r["stored"]]:
                    print(f"     {problem}")
                print(f"     {r['successes']} of {r['trials']} recorded trials succeeded")
                if args.details:
                    for trial_id, w in sorted(r["watched"].items()):
                        cpu = f"{100 * w.cpu_share:.1f} %" if w.cpu_share is not None else "-"
                        print(
                            f"     trial {trial_id}: min RTF {w.rtf_min:.3f} at {w.rtf_min_t:.1f} s,", end=""
                        )
                        print(f" tick p95 {w.tick_p95_ms:.2f} ms, CPU {cpu}")
        tracebacks = log.read_text().count("Traceback")
    print(f"tracebacks in the server's log: {tracebacks}")
    if solo is not None and math.isfinite(solo):
        print(f"one session alone, with the web server's share: {100 * solo:.1f} % of a core", end="")
        print(f"; CPU-bound count {CORES / solo:.1f}")
    print("\n".join(NOTES))
    if failures or tracebacks:
        raise SystemExit(f"{failures} bots' errors or stored differences, {tracebacks} tracebacks: see above")


if __name__ == "__main__":
    main()
