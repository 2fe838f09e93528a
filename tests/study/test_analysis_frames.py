"""A generated study with a known structure, as the export's frames (CONTRACT.md's
columns), for the analysis tests; and checks that it holds what it says."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from study.protocol.questionnaires import LIKERT_ITEMS, TLX_SUBSCALES

BASE_TIME_S = {"banana": 100.0, "cereal": 135.0, "cabinet": 95.0, "rotation": 10.0, "translation": 33.0}
"""Cartesian's mean completion time per task [s], about the paper's."""
TIME_FACTOR = {"png": 0.69, "cartesian": 1.0, "scl": 1.13, "png-vel": 0.85}
"""Each system's time as a share of Cartesian's: PnG 31 % less (the abstract's figure)."""
BASE_SWITCHES = {"banana": 9.5, "cereal": 17.0, "cabinet": 6.7, "rotation": 0.0, "translation": 2.0}
SWITCH_FACTOR = {"png": 0.67, "cartesian": 1.0, "scl": 1.0, "png-vel": 1.0}
BASE_PAUSES = {"banana": 46.0, "cereal": 71.0, "cabinet": 40.0, "rotation": 3.0, "translation": 10.0}
PAUSE_FACTOR = {"png": 0.59, "cartesian": 1.0, "scl": 1.0, "png-vel": 0.8}
TLX_MEAN = {"png": 46.0, "cartesian": 52.0, "scl": 57.0, "png-vel": 50.0}
LIKERT_MEAN = {"png": 6.0, "cartesian": 4.0, "scl": 3.5, "png-vel": 5.0}


def make_frames(
    *,
    systems: Sequence[str] = ("png", "cartesian"),
    tasks: Sequence[str] = ("banana", "cereal", "cabinet"),
    participants: int = 12,
    recorded: int = 2,
    questionnaires: bool = True,
    final: str | None = None,
    seed: int = 0,
    time_factor: Mapping[str, float] = TIME_FACTOR,
) -> dict[str, pd.DataFrame]:
    """Every participant finishes every block: ``recorded`` successful trials per task
    and system, around the means above (a participant's own speed times lognormal
    noise), a practice trial and, for the first participant, an interrupted first
    attempt (both must not count), and a TLX and Likert answer per block."""
    rng = np.random.default_rng(seed)
    people, trials, tlx, likert, rankings = [], [], [], [], []
    for number in range(1, participants + 1):
        code = f"P{number:02d}"
        order = list(systems) if number % 2 else list(reversed(systems))
        people.append(
            {
                "participant": code,
                "status": "finished",
                "slot": number - 1,
                "system_order": ";".join(order),
                "task_order": ";".join(tasks),
            }
        )
        speed = rng.lognormal(0.0, 0.15)
        block = 0
        for task in tasks:
            for system in order:
                block += 1
                trials.extend(_block_trials(rng, code, block, task, system, speed, recorded, time_factor))
                if questionnaires:
                    tlx.append(_tlx(rng, code, block, task, system))
                    likert.extend(_likert(rng, code, block, task, system))
        if final is not None:
            rankings.extend(_ranking(rng, code, final, systems))
    trial_frame = pd.DataFrame(trials)
    trial_frame.insert(0, "trial_id", range(1, len(trial_frame) + 1))
    return {
        "participants": pd.DataFrame(people),
        "trials": trial_frame,
        "tlx": pd.DataFrame(
            tlx,
            columns=["participant", "block", "task", "system", *(s.key for s in TLX_SUBSCALES), "raw_tlx"],
        ),
        "likert": pd.DataFrame(likert, columns=["participant", "block", "task", "system", "item", "rating"]),
        "rankings": pd.DataFrame(rankings, columns=["participant", "kind", "rank", "system"]),
    }


def _block_trials(rng, code, block, task, system, speed, recorded, time_factor) -> list[dict]:
    def trial(kind, index, attempt, outcome, time_s):
        return {
            "participant": code,
            "block": block,
            "system": system,
            "task": task,
            "kind": kind,
            "index": index,
            "attempt": attempt,
            "step_key": f"b{block}-{kind}-{index}",
            "seed": 0,
            "outcome": outcome,
            "completion_time_s": time_s,
            "mode_switches": int(rng.poisson(BASE_SWITCHES[task] * SWITCH_FACTOR[system])),
            "pauses": int(rng.poisson(BASE_PAUSES[task] * PAUSE_FACTOR[system])),
            "path_length_m": 1.0,
        }

    rows = [trial("practice", 1, 1, "success", 1.0)]
    for index in range(1, recorded + 1):
        if code == "P01" and index == 1:
            rows.append(trial("recorded", index, 1, "interrupted", 1.0))
        time_s = BASE_TIME_S[task] * time_factor[system] * speed * rng.lognormal(0.0, 0.1)
        rows.append(trial("recorded", index, 2 if code == "P01" and index == 1 else 1, "success", time_s))
    return rows


def _tlx(rng, code, block, task, system) -> dict:
    ratings = {
        s.key: int(np.clip(5 * round(rng.normal(TLX_MEAN[system], 12) / 5), 0, 100)) for s in TLX_SUBSCALES
    }
    return {
        "participant": code,
        "block": block,
        "task": task,
        "system": system,
        **ratings,
        "raw_tlx": sum(ratings.values()) / len(ratings),
    }


def _likert(rng, code, block, task, system) -> list[dict]:
    return [
        {
            "participant": code,
            "block": block,
            "task": task,
            "system": system,
            "item": item.key,
            "rating": int(np.clip(round(rng.normal(LIKERT_MEAN[system], 1.0)), 1, 7)),
        }
        for item in LIKERT_ITEMS
    ]


def _ranking(rng, code, kind, systems) -> list[dict]:
    """Ranked by the mean Likert score with noise: PnG first most often."""
    scores = {system: LIKERT_MEAN[system] + rng.normal(0, 1.0) for system in systems}
    order = sorted(systems, key=lambda system: -scores[system])
    if kind == "preference":
        return [{"participant": code, "kind": kind, "rank": 1, "system": order[0]}]
    return [{"participant": code, "kind": kind, "rank": rank, "system": s} for rank, s in enumerate(order, 1)]


def test_the_generated_frames_have_the_contract_columns():
    frames = make_frames()
    assert {"participant", "status", "system_order"} <= set(frames["participants"])
    assert {
        "trial_id",
        "participant",
        "block",
        "system",
        "task",
        "kind",
        "index",
        "attempt",
        "step_key",
        "outcome",
        "completion_time_s",
        "mode_switches",
        "pauses",
    } <= set(frames["trials"])
    assert {"participant", "task", "system", "raw_tlx"} <= set(frames["tlx"])
    assert set(frames["likert"]["item"]) == {item.key for item in LIKERT_ITEMS}
    assert frames["likert"]["rating"].between(1, 7).all()
    assert frames["tlx"]["raw_tlx"].between(0, 100).all()


def test_every_participant_has_each_recorded_trial_once_with_success():
    trials = make_frames(participants=4)["trials"]
    done = trials[(trials["kind"] == "recorded") & (trials["outcome"] == "success")]
    assert done.groupby(["participant", "task", "system"]).size().eq(2).all()
    assert len(done.groupby(["participant", "task", "system"])) == 4 * 3 * 2
