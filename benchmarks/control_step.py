"""Cost of one control step per control system, against one physics step, in one run.

    python benchmarks/control_step.py [--seconds S]

Each system drives the banana scene in closed loop with physics (the path
`pointandgo drive` takes) under a scripted joystick that exercises every
mode: travel, sweep and vertical moves, then rotation. Only the control
system's ``step`` is timed; the physics step of the same scene is timed in
the same run, so the ratio holds on a busy machine.
Goal (issue 3): a control step under 50 microseconds.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from controllers import SYSTEM_NAMES, JoystickSample, make_system
from scenes import make_scene
from server.teleop import Teleoperation

PHASES = (
    JoystickSample(y=0.8),
    JoystickSample(x=0.6, y=0.4),
    JoystickSample(twist=-0.5),
    JoystickSample(buttons=frozenset({"mode"})),
    JoystickSample(y=0.7, x=-0.5),
    JoystickSample(twist=0.6),
    JoystickSample(buttons=frozenset({"mode"})),
)
"""Joystick phases, each held for an equal share of the run (a button for one tick)."""


def control_step_times(system_name: str, seconds: float) -> tuple[np.ndarray, float]:
    """Per-step controller times [s] and the mean physics step time [s] over the same run."""
    teleop = Teleoperation(make_scene("banana"), make_system(system_name, scene="banana"))
    teleop.reset(seed=1)
    scene, system = teleop.scene, teleop.system
    ticks = int(seconds / teleop.control_dt_s)
    per_phase = ticks // len(PHASES)
    control_times, physics_time = [], 0.0
    for tick in range(ticks):
        phase = PHASES[min(tick // per_phase, len(PHASES) - 1)]
        sample = phase if not phase.buttons or tick % per_phase == 0 else JoystickSample()
        q, qd = scene.arm_q, scene.arm_qd
        start = time.perf_counter()
        command = system.step(q, qd, sample, teleop.control_dt_s)
        control_times.append(time.perf_counter() - start)
        scene.apply_joint_velocity(command.qd_rad_s, teleop.control_dt_s)
        start = time.perf_counter()
        scene.step(teleop.substeps)
        physics_time += time.perf_counter() - start
    return np.array(control_times), physics_time / (ticks * teleop.substeps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per system")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    print(f"{'system':<10} {'median us':>9} {'p95 us':>7} {'mj_step us':>10} {'ratio':>6}")
    for name in SYSTEM_NAMES:
        times, physics = control_step_times(name, args.seconds)
        median = float(np.median(times))
        print(
            f"{name:<10} {median * 1e6:>9.1f} {np.percentile(times, 95) * 1e6:>7.1f} "
            f"{physics * 1e6:>10.1f} {median / physics:>6.2f}"
        )
    print("ratio: median control step / mean mj_step of the banana scene, same run")


if __name__ == "__main__":
    main()
