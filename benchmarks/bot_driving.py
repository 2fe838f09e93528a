"""How well the simulated participant's driving does each task with each system.

    python benchmarks/bot_driving.py [--seeds N] [--limit S] [--tasks banana cereal cabinet]
        [--systems cartesian png png-vel scl] [--person steady|drawn]

The bot's own driving (server/bot/driver.py: the task policy's intent through the
system's stick, by a person) on the physics directly, at 60 input samples a
second, with what it sees taken from the scene itself instead of a 3D view (the
view gives the same joints to 1e-5 rad: tests/bot/test_view_and_mirror.py), and no
reaction time (the trial's clock waits for nobody here). ``steady``: no noise, no
pauses; ``drawn``: the person `pointandgo bot --seed N` draws (server/bot/human.py),
without the reaction time; both with the bot's dead zone. Prints, per task and system,
the trials that succeed within the limit and the median simulated time of those that
do.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from controllers import make_system
from controllers.policies import TASK_POLICIES
from scenes import make_scene
from server.bot.driver import Driver, drive_directly
from server.bot.hands import hands_for
from server.bot.human import Hand, Person
from server.bot.participant import DEAD_ZONE
from server.teleop import Teleoperation


def run(task: str, system: str, seed: int, limit_s: float, drawn: bool) -> float | None:
    """The simulated time to success [s], or None at the limit."""
    scene = make_scene(task)
    teleop = Teleoperation(scene, make_system(system, scene=task))
    teleop.reset(seed=seed)
    rng = np.random.default_rng([seed, 0])  # as `pointandgo bot --seed` draws its person
    person = Person.steady()
    if drawn:
        person = Person.draw(rng)
        person = Person(0.0, person.switch_pause_s, person.phase_pause_s, person.noise)
    hands = hands_for(system, teleop.system.modes, task)
    hand = Hand(person, rng, dead_zone=DEAD_ZONE)
    done, _ = drive_directly(teleop, Driver(TASK_POLICIES[task](), hands, person, hand), limit_s)
    return float(scene.data.time) if done else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--limit", type=float, default=120.0, help="simulated seconds a trial may take")
    parser.add_argument("--tasks", nargs="+", default=list(TASK_POLICIES), choices=list(TASK_POLICIES))
    parser.add_argument("--systems", nargs="+", default=["cartesian", "png", "png-vel", "scl"])
    parser.add_argument("--person", choices=["steady", "drawn"], default="steady")
    args = parser.parse_args()
    print(f"person: {args.person}; {args.seeds} seeds; limit {args.limit:g} s")
    print(f"{'task':8} {'system':10} {'done':>6} {'median s':>9}")
    for task in args.tasks:
        for system in args.systems:
            drawn = args.person == "drawn"
            times = [run(task, system, seed, args.limit, drawn) for seed in range(args.seeds)]
            done = [t for t in times if t is not None]
            median = f"{statistics.median(done):9.1f}" if done else f"{'-':>9}"
            print(f"{task:8} {system:10} {len(done):>3}/{len(times):<2} {median}", flush=True)


if __name__ == "__main__":
    main()
