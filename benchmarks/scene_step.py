"""Cost of one physics step per scene, and the real-time factor, on one core.

    python benchmarks/scene_step.py [--steps N]

For each scene: microseconds per mj_step with the arm held at its start
(everything awake: MuJoCo's sleeping is not enabled) and with joints 4-7
swinging +-0.3 rad at 0.5 Hz, targets set at 100 Hz as a controller would.
The real-time factor is the 2 ms timestep over the measured step time.
Goal (issue 2): the cereal scene at least 10x faster than real time.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from scenes import SCENE_NAMES, Scene, make_scene

CONTROL_SUBSTEPS = 5  # 100 Hz control over 2 ms physics


def time_steps(scene: Scene, steps: int, swing: bool) -> float:
    """Median over 5 runs of the seconds per mj_step."""
    q_start = scene.reset(seed=0)
    ticks = steps // CONTROL_SUBSTEPS
    runs = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(ticks):
            if swing:
                offset = np.zeros(7)
                offset[3:] = 0.3 * np.sin(np.pi * scene.data.time)
                scene.set_arm_targets(q_start + offset)
            scene.step(CONTROL_SUBSTEPS)
        runs.append((time.perf_counter() - start) / (ticks * CONTROL_SUBSTEPS))
    return float(np.median(runs))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="physics steps per run (5 runs)")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    header = f"{'scene':<12} {'nbody':>5} {'nv':>4} {'ncon':>5} {'rest us':>8} {'moving us':>9}"
    print(f"{header} {'x real time':>11}")
    for name in SCENE_NAMES:
        scene = make_scene(name)
        rest = time_steps(scene, args.steps, swing=False)
        contacts = scene.data.ncon
        moving = time_steps(scene, args.steps, swing=True)
        factor = scene.dt / max(rest, moving)
        print(
            f"{name:<12} {scene.model.nbody:>5} {scene.model.nv:>4} {contacts:>5} "
            f"{rest * 1e6:>8.1f} {moving * 1e6:>9.1f} {factor:>11.1f}"
        )
    print("real-time factor: 2 ms timestep / the slower of the two step times")


if __name__ == "__main__":
    main()
