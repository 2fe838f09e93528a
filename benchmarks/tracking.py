"""How faithfully each control system's commands are tracked with physics in the loop.

    python benchmarks/tracking.py [--starts N]

From N seeded starts of the banana scene (the user study's start noise), each
system holds one stick input for 2 s, then lets go; printed are the worst
figures over the starts. "forward" is y = 1 (Point and Go: along z3;
Cartesian: along +x), "up" is twist = 1, "sweep" is x = 1 (Point and Go
only: the wrist centre should stay put while the pointing direction turns).
Speeds are the pinch's displacement over each 10 ms control tick, as
`pointandgo drive` shows them: "peak" is the highest while held, against the
0.10 m/s cap; "stop" is how far the pinch travels after the release, and
"still" when it last moves at 2 mm/s or more.
"""

from __future__ import annotations

import argparse

import numpy as np

from controllers import ControlSettings, JoystickSample, make_system
from scenes import make_scene
from server.teleop import Teleoperation, Tick

HOLD_S = 2.0
RELEASE_S = 0.5
STILL_M_S = 0.002
"""Still: the pinch below 2 mm/s, and staying below."""


def z_axis(tick: Tick) -> np.ndarray:
    w, x, y, z = tick.pinch_quat
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def run(system: str, sample: JoystickSample, seed: int) -> tuple[Tick, list[Tick], list[Tick]]:
    """The start, the ticks while ``sample`` is held, and the ticks after the release."""
    teleop = Teleoperation(make_scene("banana"), make_system(system, scene="banana"))
    first = teleop.reset(seed=seed)
    held = [teleop.tick(sample) for _ in range(round(HOLD_S / teleop.control_dt_s))]
    released = [teleop.tick(JoystickSample()) for _ in range(round(RELEASE_S / teleop.control_dt_s))]
    return first, held, released


APPLIES: dict[str, tuple[str, ...]] = {
    "forward": ("off path mm", "tool turned deg"),
    "up": ("off path mm", "tool turned deg"),
    "sweep": ("wrist centre mm",),
}
"""The deviations that mean something for each motion (the speeds apply to all)."""
SPEEDS = ("peak % of cap", "stop mm", "still s")
COLUMNS = ("off path mm", "tool turned deg", "wrist centre mm", *SPEEDS)


def speeds(first: Tick, held: list[Tick], released: list[Tick], dt: float) -> dict[str, float]:
    """The peak pinch speed while held [% of the cap], the travel after the release
    [mm] and the time after it until the pinch is still [s]."""
    path = np.array([tick.pinch_pos for tick in [first, *held, *released]])
    per_tick = np.linalg.norm(np.diff(path, axis=0), axis=1) / dt
    after = path[len(held) :]  # from the last held tick on
    moving = np.flatnonzero(per_tick[len(held) :] >= STILL_M_S)
    return {
        "peak % of cap": 100.0 * float(per_tick[: len(held)].max()) / ControlSettings().linear_speed_m_s,
        "stop mm": 1e3 * float(np.linalg.norm(after - after[0], axis=1).max()),
        "still s": 0.0 if moving.size == 0 else float(moving[-1] + 1) * dt,
    }


def deviations(system: str, motion: str, seed: int) -> dict[str, float]:
    sample = {
        "forward": JoystickSample(y=1.0),
        "up": JoystickSample(twist=1.0),
        "sweep": JoystickSample(x=1.0),
    }
    first, ticks, released = run(system, sample[motion], seed)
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
    return worst | speeds(first, ticks, released, ticks[1].t - ticks[0].t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=10, help="seeded starts per case")
    args = parser.parse_args()
    print(f"{'system':<10} {'motion':<8} " + " ".join(f"{column:>15}" for column in COLUMNS))
    for system, motions in (("png", ("forward", "up", "sweep")), ("cartesian", ("forward", "up"))):
        for motion in motions:
            runs = [deviations(system, motion, seed) for seed in range(args.starts)]
            cells = [
                f"{max(r[column] for r in runs):>15.2f}"
                if column in APPLIES[motion] or column in SPEEDS
                else f"{'-':>15}"
                for column in COLUMNS
            ]
            print(f"{system:<10} {motion:<8} " + " ".join(cells))
    print(f"worst over {args.starts} seeded starts during {HOLD_S} s of full stick and {RELEASE_S} s after")


if __name__ == "__main__":
    main()
