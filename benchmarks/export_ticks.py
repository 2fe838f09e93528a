"""Writing ticks.csv: ticks per second the old way (records) and the new way (columns), in one run.

    python benchmarks/export_ticks.py [--trials 6] [--seconds 60] [--batch-ticks 25] [--rounds 3]

A study database is made in a temporary folder (SQLite, migrated to head; never
./data) with one participant and ``--trials`` trials, each with a log of
``--seconds`` of ticks at 100 Hz stored as the Recorder stores them: batches of
``--batch-ticks`` ticks (25: a live trial's 0.25 s; the demo study stores 1000)
encoded with study.ticklog.encode_batch. The logs are made up but have every field
changing as in a real trial: the stick with full float64 digits, neutral now and
then, mode switches and button presses, the arm, the gripper and the pinch point
moving smoothly, and each task's own progress (banana, cereal, cabinet, and the
rotation task, whose keys change as the dot comes onto the board, so that some
batches keep their progress as JSON).

Each round writes the study's ticks.csv into memory both ways, in turn:

- old: each batch decoded into records (study.ticklog.decode_batch), a page's
  frame built from them (study.export.ticks.frame_of_records) and written by
  pandas (study.export.csv_files.write_csv), as the export did until 16 December 2026;
- new: study.export.ticks.write_ticks (columns straight from the blob, cells
  written by numpy).

It prints the ticks per CPU second and per wall second of each (the machine is
shared: CPU time is the steadier figure, and the ratio of the two ways in one run
the figure to quote), whether the two texts are identical, and the peak memory of
each way (tracemalloc, in a run of its own over the longest trial).
"""

from __future__ import annotations

import argparse
import io
import math
import os
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
from sqlmodel import Session

from study.export.csv_files import frame_of, write_csv
from study.export.ticks import FILE, LoggedTrial, batch_pages, frame_of_records, write_ticks
from study.storage.database import make_engine, upgrade
from study.storage.tables import Participant, Study, TickBatch, Trial, utc_now
from study.ticklog import decode_batch, encode_batch

CONTROL_DT_S = 0.01
TASKS = ("banana", "cereal", "cabinet", "rotation")


def made_up_log(n: int, task: str, rng: np.random.Generator) -> list[dict[str, Any]]:
    """``n`` records of a trial of ``task`` with every field changing as in a real one."""
    t = np.round(np.arange(n) * CONTROL_DT_S, 6)
    phase = rng.uniform(0, 2 * math.pi, size=3)
    axes = np.stack([np.sin(t * (0.7 + 0.3 * k) + phase[k]) for k in range(3)], axis=1)
    axes += rng.normal(0, 0.01, size=axes.shape)  # the hand's tremor: every digit differs
    neutral = (t % 4.0) > 3.0  # a second of every four at rest: the dead zone gives exact zeros
    axes[neutral] = 0.0
    axes = np.clip(axes, -1.0, 1.0)
    present = (t % 20.0) < 19.5
    switches = set(np.flatnonzero(np.diff((t // 7.0).astype(int)) != 0) + 1)
    mode_index = (t // 7.0).astype(int) % 2
    modes = np.array(["translation", "rotation"])[mode_index]
    closing = int(n * 0.4)
    opening = int(n * 0.8)
    buttons = [
        ["mode"] if i in switches else (["close"] if i == closing else (["open"] if i == opening else []))
        for i in range(n)
    ]
    command = ((np.arange(n) >= closing) & (np.arange(n) < opening)).astype(float)
    gripper = np.clip(np.convolve(command, np.ones(30) / 30, mode="full")[:n], 0.0, 1.0)
    q = rng.uniform(-1.5, 1.5, size=7) + np.cumsum(rng.normal(0, 0.002, size=(n, 7)), axis=0)
    qd = np.gradient(q, CONTROL_DT_S, axis=0)
    pinch = np.array([0.5, 0.0, 0.4]) + np.cumsum(rng.normal(0, 0.0005, size=(n, 3)), axis=0)
    angle = np.cumsum(rng.normal(0, 0.002, size=n))
    quat = np.stack([np.cos(angle / 2), np.zeros(n), np.sin(angle / 2), np.zeros(n)], axis=1)
    success = np.zeros(n, bool)
    success[-1] = True
    progress = _progress(task, n, pinch, rng)
    return [
        {
            "tick": i,
            "t": t_s,
            "axes": a,
            "buttons": b,
            "present": p,
            "mode": m,
            "q": q_i,
            "qd": qd_i,
            "gripper": g,
            "gripper_command": c,
            "pinch_pos": x,
            "pinch_quat": o,
            "success": s,
            "progress": r,
        }
        for i, t_s, a, b, p, m, q_i, qd_i, g, c, x, o, s, r in zip(
            range(n),
            t.tolist(),
            axes.tolist(),
            buttons,
            present.tolist(),
            modes.tolist(),
            q.tolist(),
            qd.tolist(),
            gripper.tolist(),
            command.tolist(),
            pinch.tolist(),
            quat.tolist(),
            success.tolist(),
            progress,
            strict=True,
        )
    ]


def _progress(task: str, n: int, pinch: np.ndarray, rng: np.random.Generator) -> list[dict[str, Any]]:
    share = np.linspace(0.0, 1.0, n)
    if task == "banana":
        distance = np.abs(0.3 * (1 - share) + rng.normal(0, 0.001, n))
        return [
            {
                "banana_to_bowl_m": d,
                "banana_height_m": h,
                "banana_in_bowl": i == n - 1,
                "banana_touched_by_gripper": 0.4 < s < 0.8,
            }
            for i, (d, h, s) in enumerate(
                zip(distance.tolist(), pinch[:, 2].tolist(), share.tolist(), strict=True)
            )
        ]
    if task == "cereal":
        poured = (share**2 * 180).astype(int)
        return [
            {
                "particles_in_bowl": int(b),
                "particles_in_box": 200 - int(b) - 3,
                "particles_spilled": 3,
                "fraction_in_bowl": b / 200,
                "box_height_m": float(h),
            }
            for b, h in zip(poured.tolist(), pinch[:, 2].tolist(), strict=True)
        ]
    if task == "cabinet":
        return [{"door_angle_deg": a} for a in (90 * share**1.5 + rng.normal(0, 0.05, n)).tolist()]
    on_board = (share * 10).astype(int) % 3 != 0
    distance = 0.2 * (1 - share)
    return [
        {"dot_on_board": True, "dot_to_target_m": d, "dwell_s": round(0.01 * (i % 200), 6)}
        if on
        else {"dot_on_board": False, "dwell_s": 0.0}
        for i, (on, d) in enumerate(zip(on_board.tolist(), distance.tolist(), strict=True))
    ]


def make_study(session: Session, trials: int, seconds: float, batch_ticks: int) -> list[LoggedTrial]:
    """A study of one participant with ``trials`` logged trials."""
    study = Study(name="benchmark", preset="benchmark", preset_version="0", protocol={}, settings={}, seed=0)
    session.add(study)
    session.flush()
    assert study.id is not None
    participant = Participant(
        study_id=study.id,
        preset_version="0",
        code="B01",
        token=f"benchmark-{time.monotonic_ns()}",
        slot=0,
        system_order=["png"],
        task_order=list(TASKS),
    )
    session.add(participant)
    session.flush()
    assert participant.id is not None
    rng = np.random.default_rng(7)
    logged = []
    for number in range(trials):
        task = TASKS[number % len(TASKS)]
        trial = Trial(
            participant_id=participant.id,
            preset_version="0",
            step_key=f"b1-trial-{number + 1}",
            block=1,
            system="png",
            task=task,
            kind="recorded",
            index=number + 1,
            seed=number,
            modes=["translation", "rotation"],
            settings={},
            outcome="success",  # one running trial per participant at most
            ended_at=utc_now(),
        )
        session.add(trial)
        session.flush()
        assert trial.id is not None
        records = made_up_log(round(seconds / CONTROL_DT_S), task, rng)
        for seq, first in enumerate(range(0, len(records), batch_ticks)):
            chunk = records[first : first + batch_ticks]
            session.add(
                TickBatch(
                    trial_id=trial.id,
                    preset_version="0",
                    seq=seq,
                    first_tick=first,
                    n_ticks=len(chunk),
                    t_first=chunk[0]["t"],
                    t_last=chunk[-1]["t"],
                    data=encode_batch(chunk),
                )
            )
        session.commit()
        logged.append(LoggedTrial(trial.id, participant.code))
    return logged


def old_write_ticks(session: Session, trials: list[LoggedTrial], stream: IO[str]) -> int:
    """ticks.csv as the export wrote it before: records, then a frame from them, then pandas."""
    write_csv(frame_of(FILE, []), FILE, stream)
    rows = 0
    for trial in trials:
        for page in batch_pages(session, trial):
            records = [record for _, data in page for record in decode_batch(data)]
            write_csv(
                frame_of_records(trial.trial_id, trial.participant, records), FILE, stream, header=False
            )
            rows += len(records)
    return rows


def new_write_ticks(session: Session, trials: list[LoggedTrial], stream: IO[str]) -> int:
    return write_ticks(session, trials, stream)


Way = Callable[[Session, list[LoggedTrial], IO[str]], int]


def timed(way: Way, session: Session, trials: list[LoggedTrial]) -> tuple[float, float, int, str]:
    """CPU seconds, wall seconds, rows and text of one writing of ticks.csv."""
    out = io.StringIO()
    cpu, wall = time.process_time(), time.perf_counter()
    rows = way(session, trials, out)
    return time.process_time() - cpu, time.perf_counter() - wall, rows, out.getvalue()


def peak_mb(way: Way, session: Session, trials: list[LoggedTrial]) -> float:
    class Sink(io.StringIO):
        """Keeps nothing of what it is given."""

        def write(self, text: str) -> int:
            return len(text)

    way(session, trials, Sink())  # warm up
    tracemalloc.start()
    try:
        way(session, trials, Sink())
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=60.0, help="of trial per log [s]")
    parser.add_argument("--batch-ticks", type=int, default=25, help="ticks per stored batch")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="pointandgo-bench-") as folder:
        url = f"sqlite:///{Path(folder) / 'study.db'}"
        upgrade(url)
        engine = make_engine(url)
        with Session(engine) as session:
            made = time.perf_counter()
            trials = make_study(session, args.trials, args.seconds, args.batch_ticks)
            ticks = args.trials * round(args.seconds / CONTROL_DT_S)
            print(
                f"{args.trials} trials of {args.seconds:g} s ({ticks} ticks, batches of {args.batch_ticks}),"
                f" stored in {time.perf_counter() - made:.1f} s; load average {os.getloadavg()[0]:.1f}"
            )
            print(f"{'round':>5} {'way':>4} {'ticks/CPU s':>12} {'ticks/wall s':>13} {'MB':>7}")
            ratios = []
            for number in range(1, args.rounds + 1):
                old = timed(old_write_ticks, session, trials)
                new = timed(new_write_ticks, session, trials)
                for name, (cpu, wall, rows, text) in (("old", old), ("new", new)):
                    mb = len(text) / 1e6
                    print(f"{number:>5} {name:>4} {rows / cpu:>12.0f} {rows / wall:>13.0f} {mb:>7.1f}")
                assert old[2] == new[2] == ticks, (old[2], new[2], ticks)
                same = old[3] == new[3]
                verdict = "identical" if same else "DIFFERENT"
                print(f"{'':>5} the texts are {verdict}; new / old {old[0] / new[0]:.1f} x (CPU)")
                ratios.append(old[0] / new[0])
            longest = trials[:1]
            print(
                f"speed-up (CPU time, median of {len(ratios)} rounds): {float(np.median(ratios)):.1f} x;"
                f" {ticks} ticks of {len(old[3]) / ticks:.0f} bytes each"
            )
            old_mb, new_mb = (
                peak_mb(old_write_ticks, session, longest),
                peak_mb(new_write_ticks, session, longest),
            )
            print(
                f"peak memory writing one {args.seconds:g} s trial (tracemalloc):"
                f" old {old_mb:.1f} MB, new {new_mb:.1f} MB"
            )
        engine.dispose()


if __name__ == "__main__":
    main()
