"""Issue 19, faults: a bot's network stops for 2 s mid-trial (its process frozen with
SIGSTOP: its sockets stay open and nothing comes through them, as on a network that
stalls). The arm stops within 250 ms of the last input, stays stopped, and the trial
goes on when the input comes back, to its end as usual; nothing of it is lost."""

import json
import signal
import time

import numpy as np
import pytest
from sqlmodel import Session, col, select

from server.background import running_server
from study.storage.database import make_engine
from study.storage.tables import TickBatch, Trial
from study.ticklog import decode_batch
from tests.bot.bot_study import CONTROL_DT_S, make_participants, start_bot

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

STOPS = 3
STOP_S = 2.0
BETWEEN_S = 2.0
INTO_TRIAL_S = 2.5
"""After the tutorial's answers the bot starts its trial: by then it drives."""
LIMIT_S = INTO_TRIAL_S + STOPS * (STOP_S + BETWEEN_S) + 2.0
STOPPED_WITHIN_S = 0.25
"""The issue's bound: the robot stops within 250 ms of the last input."""
STILL_M_S = 0.002
"""The gripper moving slower than this is still: benchmarks/tracking.py's "still" (the
speed cap is 0.1 m/s; a released arm settles below it within 0.04 s) ..."""
STILL_RAD_S = 0.02
"""... and turning slower than this (3 % of the 0.6 rad/s cap: rotation mode turns the
gripper about its own pinch point, which then does not move)."""
MOVING_M_S, MOVING_RAD_S = 0.01, 0.1
AFTER_S = 2.0
"""The input back, the bot goes on driving within this."""


def _runs(present: np.ndarray, t: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) tick of each run with nobody at the stick, after someone first was."""
    runs, first = [], None
    started = int(np.argmax(present))
    for i in range(started, len(present)):
        if not present[i] and first is None:
            first = i
        elif present[i] and first is not None:
            runs.append((first, i - 1))
            first = None
    return [(a, b) for a, b in runs if t[b] - t[a] > STOP_S / 2]


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_the_arm_stops_while_the_network_does_and_the_trial_goes_on(database_url, tmp_path):
    (token,) = make_participants(database_url, systems=["cartesian"], limit_s=LIMIT_S)
    log = tmp_path / "server.log"
    with running_server(log=log, environment={"POINTANDGO_DATABASE_URL": database_url}) as url:
        bot = start_bot(url, token, view=False, speed=1.0)
        assert bot.stdout is not None
        for text in bot.stdout:
            line = json.loads(text)
            if line.get("step") == "b1-tutorial" and "answers" in line:
                break
        time.sleep(INTO_TRIAL_S)
        for _ in range(STOPS):
            bot.send_signal(signal.SIGSTOP)
            time.sleep(STOP_S)
            bot.send_signal(signal.SIGCONT)
            time.sleep(BETWEEN_S)
        out, err = bot.communicate(timeout=120)
    assert bot.returncode == 0, err[-2000:]
    lines = [json.loads(text) for text in out.splitlines()]
    assert lines[-1]["status"] == "finished"
    assert "Traceback" not in log.read_text()

    engine = make_engine(database_url)
    with Session(engine) as db:
        (trial,) = db.exec(select(Trial).where(col(Trial.kind) == "recorded")).all()
        batches = db.exec(
            select(TickBatch).where(col(TickBatch.trial_id) == trial.id).order_by(col(TickBatch.seq))
        )
        records = [record for batch in batches for record in decode_batch(batch.data)]
    engine.dispose()
    # the trial ran to its end as usual, every tick of it stored
    assert trial.outcome in ("timeout", "success")
    assert [r["tick"] for r in records] == list(range(trial.ticks))
    assert trial.ticks == round(trial.completion_time_s / CONTROL_DT_S) + 1
    t = np.array([r["t"] for r in records])
    present = np.array([bool(r["present"]) for r in records])
    pinch = np.array([r["pinch_pos"] for r in records])
    speed = np.r_[0.0, np.linalg.norm(np.diff(pinch, axis=0), axis=1) / np.diff(t)]
    quats = np.array([r["pinch_quat"] for r in records], dtype=float)  # wxyz
    (w0, v0), (w1, v1) = (quats[:-1, :1], quats[:-1, 1:]), (quats[1:, :1], quats[1:, 1:])
    between = w0 * v1 - w1 * v0 - np.cross(v1, v0)  # the vector part of q1 q0*: sin(angle / 2)
    turn = np.r_[0.0, 2 * np.arcsin(np.clip(np.linalg.norm(between, axis=1), 0.0, 1.0)) / np.diff(t)]
    still_at = (speed < STILL_M_S) & (turn < STILL_RAD_S)
    moving_at = (speed > MOVING_M_S) | (turn > MOVING_RAD_S)
    axes = np.array([r["axes"] for r in records])
    changed = np.r_[False, np.any(axes[1:] != axes[:-1], axis=1)]
    """The ticks at which the stick read differently: an input arrived that moved it (a
    hand that holds the stick is never quite still; one that has let it go sends the same
    neutral each time, so a stop during a pause shows no last change)."""
    stops = _runs(present, t)
    assert len(stops) == STOPS, [(t[a], t[b]) for a, b in stops]
    while_moving, moved_again = 0, 0
    for first, last in stops:
        assert present[last + 1 : last + 50].all(), "the input came back, and stayed"
        last_change_s = t[np.flatnonzero(changed[:first])[-1]]
        still = (t >= last_change_s + STOPPED_WITHIN_S) & (t <= t[last])
        assert still_at[still].all(), f"moving 250 ms after the last input, at {t[first]:.2f} s"
        while_moving += bool(moving_at[(t >= last_change_s - 0.1) & (t <= last_change_s)].any())
        after = (t > t[last]) & (t <= t[last] + AFTER_S)
        moved_again += bool(moving_at[after].any())
    assert while_moving >= 1, "at least one stop came while the arm moved: else it tells nothing"
    assert moved_again >= 1, "the arm moved again once the input came back"
