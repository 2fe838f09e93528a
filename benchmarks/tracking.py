"""How faithfully each control system's commands are tracked with physics in the loop.

    python benchmarks/tracking.py [--starts N]

From N seeded starts of the banana scene (the user study's start noise), each
system holds one stick input for 2 s; printed are the worst deviations over
the starts. "forward" is y = 1 (Point and Go: along z3; Cartesian: along +x),
"up" is twist = 1, "sweep" is x = 1 (Point and Go only: the wrist centre
should stay put while the pointing direction turns).
"""

from __future__ import annotations

import argparse

import numpy as np

from controllers import JoystickSample, make_system
from scenes import make_scene
from server.teleop import Teleoperation, Tick

HOLD_S = 2.0


def z_axis(tick: Tick) -> np.ndarray:
    w, x, y, z = tick.pinch_quat
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def run(system: str, sample: JoystickSample, seed: int) -> tuple[Tick, list[Tick]]:
    teleop = Teleoperation(make_scene("banana"), make_system(system))
    first = teleop.reset(seed=seed)
    return first, [teleop.tick(sample) for _ in range(round(HOLD_S / teleop.control_dt_s))]


APPLIES: dict[str, tuple[str, ...]] = {
    "forward": ("off path mm", "tool turned deg"),
    "up": ("off path mm", "tool turned deg"),
    "sweep": ("wrist centre mm",),
}
"""The figures that mean something for each motion."""
COLUMNS = ("off path mm", "tool turned deg", "wrist centre mm")


def deviations(system: str, motion: str, seed: int) -> dict[str, float]:
    sample = {
        "forward": JoystickSample(y=1.0),
        "up": JoystickSample(twist=1.0),
        "sweep": JoystickSample(x=1.0),
    }
    first, ticks = run(system, sample[motion], seed)
    if motion == "forward":
        direction = first.z3 if system != "cartesian" else np.array([1.0, 0.0, 0.0])
    else:
        direction = np.array([0.0, 0.0, 1.0])
    worst = {"off path mm": 0.0, "tool turned deg": 0.0, "wrist centre mm": 0.0}
    for tick in ticks:
        moved = tick.pinch_pos - first.pinch_pos
        if motion != "sweep":
            off_path = moved - (moved @ direction) * direction
            worst["off path mm"] = max(worst["off path mm"], 1e3 * float(np.linalg.norm(off_path)))
            cosine = float(np.clip(z_axis(tick) @ z_axis(first), -1.0, 1.0))
            worst["tool turned deg"] = max(worst["tool turned deg"], float(np.degrees(np.arccos(cosine))))
        else:
            wrist = 1e3 * float(np.linalg.norm(tick.wrist_center - first.wrist_center))
            worst["wrist centre mm"] = max(worst["wrist centre mm"], wrist)
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=10, help="seeded starts per case")
    args = parser.parse_args()
    print(f"{'system':<10} {'motion':<8} " + " ".join(f"{column:>15}" for column in COLUMNS))
    for system, motions in (("png", ("forward", "up", "sweep")), ("cartesian", ("forward", "up"))):
        for motion in motions:
            runs = [deviations(system, motion, seed) for seed in range(args.starts)]
            cells = [
                f"{max(r[column] for r in runs):>15.2f}" if column in APPLIES[motion] else f"{'-':>15}"
                for column in COLUMNS
            ]
            print(f"{system:<10} {motion:<8} " + " ".join(cells))
    print(f"worst over {args.starts} seeded starts during {HOLD_S} s of full stick")


if __name__ == "__main__":
    main()
