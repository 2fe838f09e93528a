"""Success rate, duration and simulation speed of the scripted task demonstrations.

    python benchmarks/demonstrations.py [--seeds N] [--first S] [--tasks banana cereal cabinet]

For each task: demonstrations from seeds S .. S+N-1 (default 0 .. 19), each
judged by the task's own success test (controllers.policies.demonstrate), and
the fraction that succeed; the mean and longest simulated duration of the
successful ones; and the simulation speed, simulated seconds per wall-clock
second over all of the task's runs (physics, policy and IK together), on one
core. The seeds that fail are listed.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from controllers.policies import TASK_POLICIES, demonstrate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="demonstrations per task")
    parser.add_argument("--first", type=int, default=0, help="the first seed")
    parser.add_argument("--tasks", nargs="+", default=list(TASK_POLICIES), choices=list(TASK_POLICIES))
    args = parser.parse_args()
    if args.seeds < 1:
        parser.error("--seeds must be at least 1")
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    seeds = range(args.first, args.first + args.seeds)
    print(f"seeds {seeds.start}..{seeds.stop - 1}")
    header = f"{'task':<8} {'success':>9} {'rate':>6} {'mean s':>7} {'max s':>6} {'sim s / wall s':>15}"
    print(f"{header}  failed seeds")
    for task in args.tasks:
        durations, failed, simulated = [], [], 0.0
        start = time.perf_counter()
        for seed in seeds:
            demonstration = demonstrate(task, seed)
            simulated += demonstration.duration_s
            if demonstration.success:
                durations.append(demonstration.duration_s)
            else:
                failed.append(seed)
        wall = time.perf_counter() - start
        successes = len(durations)
        mean = f"{np.mean(durations):7.1f}" if durations else f"{'-':>7}"
        longest = f"{np.max(durations):6.1f}" if durations else f"{'-':>6}"
        print(
            f"{task:<8} {successes:>4} / {len(seeds):<2} {successes / len(seeds):>6.0%} {mean} {longest} "
            f"{simulated / wall:>15.2f}  {' '.join(map(str, failed)) or '-'}"
        )
    print("durations: simulated seconds of the successful runs; speed over all runs, one core")


if __name__ == "__main__":
    main()
