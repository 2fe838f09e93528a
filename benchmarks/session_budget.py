"""Where one live session's CPU goes: py-spy samples a trial's session process, the web
server and the simulated participant (`pointandgo bot --view`) that drives the trial.

    python benchmarks/session_budget.py [--scene cereal] [--system png] [--seconds 10]

`pointandgo serve` runs on a SQLite database in a temporary folder, with one
participant whose study is one recorded trial of ``--system`` on ``--scene`` (a
tutorial first); once the trial has run a few seconds, py-spy samples the three
processes for ``--seconds`` (every thread, 250 times a second). A sample is one
thread's stack; one whose innermost frame waits (a lock, a condition, select, poll) is
idle and not counted. Each counted sample goes to the first part, looking from the innermost
frame out, whose code it is in:

- physics: the scene's step (scenes/scene.py) and mujoco;
- control: the control systems (controllers/) and the teleoperation around them;
- task: the task's success and progress (scenes/tasks/, scenes/props.py);
- logging: the trial log (server/live/trial_log.py, study/ticklog.py);
- view: the frame built and handed to viser (server/live/viewer.py, cues, overlays,
  viser's own property setters), and viser's websocket loop that sends it;
- hand-offs: waking another thread (``call_soon_threadsafe``, the event loop's self-pipe);
- pipe: the session's state and log sent to the web server (the multiprocessing pipe);
- in the web server: the relay of the view, the input socket, the recorder, the rest;
- in the bot: reading the view (bot view: its socket, the messages decoded, the
  poses set in its copy of the scene), its driving (the task policy, the hands, the
  person) and its input socket.

The figures are % of one core, over the sampled time (py-spy's sample rate times the
seconds is a core's worth of samples, per thread). Beside them, each process's whole
CPU over the same time (psutil), split into user and kernel time. The sampled parts add
up to less: py-spy reads the process without stopping it (``--nonblocking``) and drops
a sample it cannot read whole, and it takes a thread in a system call for idle; the
kernel's part of the difference is psutil's kernel time.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import psutil
from bots import enrol, preset  # beside this script

from server.background import running_server
from study.storage.database import upgrade

PY_SPY = Path(sys.executable).parent / "py-spy"
RATE_HZ = 250
WAITING = (
    "wait (threading.py",
    "select (selectors.py",
    "_poll (multiprocessing",
    "poll (multiprocessing",
    "Event.wait",
    "Condition.wait",
    "EpollSelector.select",
    "_PollLikeSelector.select",
    "sleep",
)
"""Innermost frames of a thread that waits: idle samples (py-spy counts some of them)."""
NAMES = ("session", "web", "bot")
"""The processes sampled: the trial's session, the web server, the bot (py-spy's files)."""
PARTS = (
    ("hand-offs", ("call_soon_threadsafe", "_write_to_self")),
    ("pipe", ("multiprocessing/connection.py", "server/simprocess/")),
    ("logging", ("server/live/trial_log.py", "study/ticklog.py", "server/trials/recorder.py")),
    ("task", ("scenes/tasks/", "scenes/props.py")),
    ("physics", ("scenes/scene.py", "mujoco")),
    ("control", ("controllers/", "server/teleop.py")),
    ("relay", ("server/webapp/routes/viewer.py", "server/webapp/camera_relay.py")),
    ("input socket", ("server/webapp/routes/input_socket.py", "server/live/input_window.py")),
    (
        "view",
        (
            "server/live/viewer.py",
            "server/live/cue",
            "server/live/cameras.py",
            "viser/",
            "msgspec",
            "msgpack",
        ),
    ),
    ("session loop", ("server/live/loop.py", "server/live/session_process.py")),
    ("bot view", ("server/bot/view.py", "server/bot/mirror.py")),
    ("bot driving", ("server/bot/driver.py", "server/bot/hands.py", "server/bot/human.py", "policies/")),
    ("bot", ("server/bot/",)),
)
"""Each part and the code it is: the first part a frame matches, from the innermost frame out."""


def part_of(frames: list[str]) -> str | None:
    """The part a sample's stack (outermost frame first) is spent in; None when idle."""
    if not frames:  # in native code with no Python frame above it
        return "other"
    if any(waiting in frames[-1] for waiting in WAITING):
        return None
    for frame in reversed(frames):
        for part, places in PARTS:
            if any(place in frame for place in places):
                return part
    return "other"


def budget(raw: Path, seconds: float) -> Counter[str]:
    """% of a core per part, from py-spy's raw output (one stack and its count a line)."""
    counts: Counter[str] = Counter()
    for line in raw.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        part = part_of(stack.split(";")[1:])  # the first "frame" names the thread
        if part is not None:
            counts[part] += int(count)
    return Counter({part: 100 * n / (RATE_HZ * seconds) for part, n in counts.items()})


def sample(pid: int, seconds: float, out: Path) -> subprocess.Popen[bytes]:
    command = [str(PY_SPY), "record", "--pid", str(pid), "--duration", str(int(seconds))]
    command += ["--rate", str(RATE_HZ), "--format", "raw", "--output", str(out), "--threads", "--nonblocking"]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="cereal")
    parser.add_argument("--system", default="png")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--raw", type=Path, help="a folder to keep py-spy's samples in")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as temporary:
        folder = args.raw or Path(temporary)
        folder.mkdir(parents=True, exist_ok=True)
        database_url = f"sqlite:///{folder / 'study.db'}"
        upgrade(database_url)
        (token,) = enrol(database_url, preset(args.scene, [args.system], args.seconds + 20.0), 1)
        with running_server(environment={"POINTANDGO_DATABASE_URL": database_url}) as url:
            command = [sys.executable, "-m", "server.cli", "bot", f"{url}/p/{token}", "--view", "--json"]
            bot = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
            assert bot.stdout is not None
            for text in bot.stdout:
                line = json.loads(text)
                if line.get("step") == "b1-tutorial" and "answers" in line:
                    break
            time.sleep(5.0)  # into the recorded trial, the bot's probe done
            (server,) = (p for p in psutil.Process().children() if "serve" in p.cmdline())
            (fork_server,) = (p for p in server.children() if "forkserver" in " ".join(p.cmdline()))
            (session,) = fork_server.children()
            watched = (session, server, psutil.Process(bot.pid))
            used = [process.cpu_times() for process in watched]
            began = time.monotonic()
            samplers = [
                sample(process.pid, args.seconds, folder / f"{name}.txt")
                for process, name in zip(watched, NAMES, strict=True)
            ]
            for sampler in samplers:
                sampler.wait()
            elapsed = time.monotonic() - began
            measured = [_cpu(p, u, elapsed) for p, u in zip(watched, used, strict=True)]
            bot.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                bot.wait(timeout=10)
        parts = [budget(folder / f"{name}.txt", args.seconds) for name in NAMES]
    print(f"scene {args.scene}, system {args.system}: {args.seconds:.0f} s of one trial, % of a core")
    print(f"{'process':<11} {'part':<13} {'%':>5}")
    for process, its_parts, cpu in zip(("session", "web server", "bot"), parts, measured, strict=True):
        for part, percent in its_parts.most_common():
            print(f"{process:<11} {part:<13} {percent:>5.1f}")
        print(f"{process:<11} {'all sampled':<13} {sum(its_parts.values()):>5.1f}")
        print(
            f"{process:<11} {'CPU (psutil)':<13} {sum(cpu):>5.1f}  (user {cpu[0]:.1f}, kernel {cpu[1]:.1f})"
        )
    print("sampled: what py-spy saw running, from the samples it could read whole; CPU: the process's")
    print("user and kernel time over the same seconds (psutil)")


def _cpu(process: psutil.Process, before: Any, elapsed_s: float) -> tuple[float, float]:
    """The process's CPU since ``before`` (its cpu_times then), user and kernel, % of a core."""
    now = process.cpu_times()
    return 100 * (now.user - before.user) / elapsed_s, 100 * (now.system - before.system) / elapsed_s


if __name__ == "__main__":
    main()
