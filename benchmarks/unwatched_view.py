"""What a live session's view costs while nobody watches it: one process's CPU time, a
session loop stepped in real time with its arm driven, three ways.

    python benchmarks/unwatched_view.py [--scene banana] [--seconds 10]

- no view: the loop alone (Settings.viewer off);
- watched: its viser server is told one view is open (as the web server does for each
  relayed view), so it makes and sends a frame each display period (no socket reads
  them: viser's serialising and queueing are counted, the socket's writes are not);
- unwatched: a view with none open (a page that has closed it, a bot without
  ``--view``): no frame is made.

Each runs in a fresh process, one after the other; the figure is the share of one core
over ``--seconds``, after a second of warm-up. Compare the rows of one run.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

CASES = ("no view", "watched", "unwatched")


def measure(case: str, scene: str, seconds: float) -> float:
    """The share of a core that one session loop took over ``seconds`` [s]."""
    from controllers import JoystickSample
    from server.live.loop import SessionLoop
    from server.settings import Settings

    loop = SessionLoop(scene, "png", Settings(), seed=1, viewer=case != "no view")
    if loop.viewer is not None and case == "watched":
        loop.viewer.watchers = 1
    loop.start()
    try:
        push = JoystickSample(y=0.5)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:  # warm-up
            loop.latch.put(push, time.monotonic())
            time.sleep(0.02)
        used = resource.getrusage(resource.RUSAGE_SELF)
        began = time.monotonic()
        while time.monotonic() < began + seconds:
            loop.latch.put(push, time.monotonic())
            time.sleep(0.02)
        now = resource.getrusage(resource.RUSAGE_SELF)
        elapsed = time.monotonic() - began
    finally:
        loop.close()
    cpu = (now.ru_utime + now.ru_stime) - (used.ru_utime + used.ru_stime)
    return cpu / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="banana")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--case", choices=CASES, help=argparse.SUPPRESS)  # one case, in this process
    args = parser.parse_args()
    if args.case is not None:
        print(f"{measure(args.case, args.scene, args.seconds):.3f}")
        return
    print(f"{args.scene}, png, {args.seconds:.0f} s each, share of one core:")
    for case in CASES:
        command = [sys.executable, __file__, "--case", case, "--scene", args.scene]
        command += ["--seconds", str(args.seconds)]
        done = subprocess.run(command, capture_output=True, text=True, check=True)
        print(f"  {case:<10} {done.stdout.strip().splitlines()[-1]}")


if __name__ == "__main__":
    main()
