"""A small study made through the real flow (study.participants.progress) for the
export's tests: three participants, trials with stored tick logs, questionnaires and
a ranking; what each step stored is kept, to check the exported files against."""

import math
from dataclasses import dataclass, field

from sqlmodel import Session

from study.metrics import trial_metrics
from study.participants.enrolment import create_study, withdraw
from study.participants.progress import complete_step, current_step, finish_trial, start_trial, view
from study.protocol.presets import Preset, load_preset
from study.protocol.questionnaires import LIKERT_ITEMS, TLX_SUBSCALES
from study.storage.tables import Participant, Study, TickBatch, Trial
from study.ticklog import encode_batch
from tests.lab import LAB_CONTACT
from tests.ticks import tick_records

SYSTEMS = ("png", "cartesian")
BATCH_TICKS = 25
"""Ticks per stored batch: 0.25 s at 100 Hz, as the live session sends them."""

SHORT = Preset.from_protocol(
    {
        **load_preset("paper-user-study").protocol(),
        "name": "export-walk",
        "version": "export-1",
        "systems": [{"name": name, "modes": ["translation", "rotation"]} for name in SYSTEMS],
        "tasks": [{"scene": "banana"}],
        "practice_trials": 1,
        "recorded_trials": 1,
        "questionnaires_per_block": ["tlx", "likert"],
        "final": "ranking",
    }
)
"""One task, two systems, a practice and a recorded trial each, both questionnaires, a ranking."""


@dataclass
class MadeStudy:
    study: Study
    participants: list[Participant]
    logs: dict[int, list[dict]] = field(default_factory=dict)
    """Trial id -> the records stored for it."""
    tlx: dict[tuple[str, str], dict[str, int]] = field(default_factory=dict)
    """(participant code, real system) -> the TLX answers submitted."""
    likert: dict[tuple[str, str], dict[str, int]] = field(default_factory=dict)
    rankings: dict[str, list[str]] = field(default_factory=dict)
    """Participant code -> the labels ranked, best first."""


def moving_records(n, *, seed=0, success=True, progress=None):
    """``n`` records of a trial: the stick moving with pauses, a mode switch and back,
    the gripper closed midway, the pinch point moving, success at the last tick."""
    axes = [
        [0.0, 0.0, 0.0] if (i // 20) % 3 == 2 or i == 0 else [math.sin(i / 7 + seed), -0.5, 0.25 * seed]
        for i in range(n)
    ]
    modes = ["rotation" if n // 3 <= i < 2 * n // 3 else "translation" for i in range(n)]
    buttons = [
        ["mode"] if i in (n // 3, 2 * n // 3) else (["close"] if i == n // 2 else []) for i in range(n)
    ]
    pinch = [[0.5 + 0.001 * i, 0.1 * math.cos(i / 50), 0.4 - 0.0005 * i] for i in range(n)]
    changes = {
        "axes": axes,
        "mode": modes,
        "buttons": buttons,
        "present": [i % 50 != 49 for i in range(n)],
        "gripper_command": [1.0 if i >= n // 2 else 0.0 for i in range(n)],
        "gripper": [min(1.0, max(0.0, (i - n // 2) / 30)) for i in range(n)],
        "q": [[0.1 * k + 0.001 * i for k in range(7)] for i in range(n)],
        "qd": [[0.01 * k - 0.0001 * i for k in range(7)] for i in range(n)],
        "pinch_pos": pinch,
        "pinch_quat": [[math.cos(i / 400), 0.0, math.sin(i / 400), 0.0] for i in range(n)],
        "success": [success and i == n - 1 for i in range(n)],
        "progress": progress
        or [
            {
                "banana_to_bowl_m": 0.3 - 0.001 * i,
                "banana_height_m": 0.02,
                "banana_in_bowl": i == n - 1,
                "banana_touched_by_gripper": i > n // 2,
            }
            for i in range(n)
        ],
    }
    return tick_records(n, **changes)


def store_log(session: Session, trial: Trial, records, batch_ticks=BATCH_TICKS):
    """Store ``records`` as the Recorder does: batches 0, 1, … of ``batch_ticks`` ticks."""
    for seq, first in enumerate(range(0, len(records), batch_ticks)):
        chunk = records[first : first + batch_ticks]
        session.add(
            TickBatch(
                trial_id=trial.id,
                preset_version=trial.preset_version,
                seq=seq,
                first_tick=first,
                n_ticks=len(chunk),
                t_first=chunk[0]["t"],
                t_last=chunk[-1]["t"],
                data=encode_batch(chunk),
            )
        )
    session.commit()


def run_trial(session, made, participant, key, records, outcome="success"):
    trial = start_trial(session, participant, key)
    store_log(session, trial, records)
    made.logs[trial.id] = records
    metrics = trial_metrics(records, trial.settings["pause_threshold_s"])
    finish_trial(
        session,
        trial.id,
        outcome,
        metrics,
        ticks=len(records),
        reason="test" if outcome != "success" else None,
    )
    return trial


def do_step(session, made, participant, number):
    """Complete the current step as a participant would (answers that differ by
    participant and block)."""
    step = current_step(session, participant)
    labels = view(session, participant)["labels"]
    code = participant.code
    if step.kind == "trial":
        run_trial(session, made, participant, step.key, moving_records(60 + 17 * number, seed=number))
        return
    body: dict = {}
    if step.kind == "tutorial":
        free = start_trial(session, participant, step.key)
        records = moving_records(30, seed=number, success=False)
        store_log(session, free, records)
        made.logs[free.id] = records
    elif step.kind == "consent":
        body = {"consent": True}
    elif step.kind == "about_you":
        body = {"age": 20 + number, "gender": "NA, in my words", "handedness": "left"}
    elif step.kind == "joystick":
        body = {"mapping": {"deadZone": 0.15}, "dead_zone": 0.15}
    elif step.kind == "tlx":
        body = {s.key: (5 * (number + k)) % 105 for k, s in enumerate(TLX_SUBSCALES)}
        made.tlx[(code, step.system)] = body
    elif step.kind == "likert":
        body = {item.key: 1 + (number + k) % 7 for k, item in enumerate(LIKERT_ITEMS)}
        made.likert[(code, step.system)] = body
    elif step.kind == "ranking":
        body = {"order": labels[::-1]}
        made.rankings[code] = labels[::-1]
    complete_step(session, participant, step.key, body)


def make_study(session: Session) -> MadeStudy:
    """P01 does everything; P02 has an interrupted trial run again and stops before a
    Likert step; P03 consents and withdraws."""
    study, participants = create_study(
        session, SHORT, 3, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=77, name="Export, ü"
    )
    made = MadeStudy(study, participants)
    first, second, third = participants
    for number in range(1, 20):
        if current_step(session, first).kind == "finish":
            break
        do_step(session, made, first, number)
    while current_step(session, second).key != "b1-trial-1":
        do_step(session, made, second, 40)
    varying = [
        {"dot_on_board": False, "dwell_s": 0.0}
        if i % 2
        else {"dot_on_board": True, "dot_to_target_m": 0.05, "dwell_s": 0.01 * i, "mystery": "x"}
        for i in range(40)
    ]
    run_trial(
        session, made, second, "b1-trial-1", moving_records(40, progress=varying), outcome="interrupted"
    )
    while current_step(session, second).key != "b1-likert":
        do_step(session, made, second, 41)
    do_step(session, made, third, 60)
    do_step(session, made, third, 60)
    withdraw(session, third)
    return made
