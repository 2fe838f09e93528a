"""``pointandgo demo-study``: a study filled with simulated participants, so that an
experimenter sees every admin, export and results page before running anyone.

The study is made by ``create_study`` (audited as "demo-study") and marked
``Study.demo``. Its participants are walked through the real flow
(:mod:`server.demo.walk`): all of them to the end but three, one withdrawn a third
of the way, one left in the middle of a block (its trial interrupted, to run again),
one not started. A few recorded trials run out of time.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np
import sqlalchemy as sa
from sqlmodel import Session

from controllers import SYSTEM_NAMES
from server.demo import DEFAULT_PARTICIPANTS, DEFAULT_PRESET, MAX_PARTICIPANTS, MIN_PARTICIPANTS
from server.demo.profiles import CONDITIONS
from server.demo.walk import ACTOR, DEMO_CONTACT, Walked
from server.demo.workers import Job, run
from server.protocols import runnable
from server.simprocess.fork_server import PROCESSES, no_main_module
from study.errors import StudyError
from study.participants.enrolment import SEED_LIMIT, create_study, derive_seed
from study.participants.participant_state import row_id
from study.participants.progress import participant_plan
from study.protocol.presets import Preset, load_preset
from study.storage.tables import Participant, Study, utc_now

TIMEOUT_SHARE = 0.03
"""The share of finished participants' recorded trials that run out of time (at least one)."""
NAME_MAX_CHARS = 200
MAX_WORKERS = 8
"""The most processes that walk participants at once."""

STATES = ("finished", "withdrawn", "part way", "not started")


class DemoError(StudyError, ValueError):
    """A demo study that cannot be made as asked; the message says what can."""


@dataclass(frozen=True)
class DemoStudy:
    """The demo study made: its id, name and seed (the same seed makes it again), each
    participant's state (code -> one of STATES), the trials and ticks stored, how long
    it took [s], the CPU time its walks took [s] and in how many processes."""

    study_id: int
    name: str
    seed: int
    states: dict[str, str]
    trials: int
    ticks: int
    seconds: float
    cpu_s: float
    processes: int


def check(preset: str, participants: int, seed: int | None, name: str | None) -> Preset:
    """The preset, loaded, if a demo study can be made so; else a :class:`DemoError`
    that says what can (nothing is stored before this passes)."""
    if preset not in CONDITIONS:
        raise DemoError(f"preset: a demo study is made of one of {', '.join(CONDITIONS)}, got {preset!r}")
    whole = isinstance(participants, int) and not isinstance(participants, bool)
    if not whole or not MIN_PARTICIPANTS <= participants <= MAX_PARTICIPANTS:
        raise DemoError(
            f"participants: a whole number from {MIN_PARTICIPANTS} (one who finishes, one withdrawn, one part"
            f" way, one not started) to {MAX_PARTICIPANTS}, got {participants!r}"
        )
    if seed is not None and (
        isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT
    ):
        raise DemoError(f"seed: a whole number from 0 to 2**63 - 1, got {seed!r}")
    if name is not None and not 1 <= len(name.strip()) <= NAME_MAX_CHARS:
        raise DemoError(f"name: 1 to {NAME_MAX_CHARS} characters, got {len(name.strip())}")
    loaded = runnable(load_preset(preset))
    missing = [
        f"{s.name} in {t.scene}"
        for t in loaded.tasks
        for s in loaded.systems
        if (s.name, t.scene) not in CONDITIONS[preset]
    ]
    if missing:
        raise DemoError(f"preset {preset}: no figures to simulate {', '.join(missing)} with")
    return loaded


def make_demo_study(
    engine: sa.Engine,
    *,
    preset: str = DEFAULT_PRESET,
    participants: int = DEFAULT_PARTICIPANTS,
    seed: int | None = None,
    name: str | None = None,
    grace_s: float = 15.0,
    workers: int | None = None,
) -> DemoStudy:
    """Make a demo study on ``engine``'s database (at the schema's head). ``seed``
    (default: at random) makes the same study again; ``grace_s`` is the page's
    reconnect grace [s] the interrupted trial's reason names (Settings);
    ``workers``: processes that walk participants side by side (default: one per
    core, at most MAX_WORKERS; 1 walks them in this process)."""
    began = time.monotonic()
    loaded = check(preset, participants, seed, name)
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise DemoError(f"workers: a whole number from 1 to {MAX_WORKERS}, got {workers!r}")
    with Session(engine) as db:
        study, enrolled = create_study(
            db,
            loaded,
            participants,
            known_systems=SYSTEM_NAMES,
            name=name.strip() if name else f"Demo: {loaded.title}, {utc_now():%Y-%m-%d %H:%M} UTC",
            seed=seed,
            actor=ACTOR,
            demo=True,
            contact=DEMO_CONTACT,
        )
        assert study.id is not None  # stored
        *finishing, leaving, part_way, waiting = enrolled
        timeouts = frozenset(_timeouts(db, study, finishing))
        states = {p.code: "finished" for p in finishing}
        states |= {leaving.code: "withdrawn", part_way.code: "part way", waiting.code: "not started"}
        url = engine.url.render_as_string(hide_password=False)
        jobs = [
            Job(url, study.id, row_id(p), states[p.code], timeouts, grace_s)
            for p in (*finishing, leaving, part_way)
        ]
        study_id, study_name, study_seed = study.id, study.name, study.seed
    processes = min(workers or os.cpu_count() or 1, MAX_WORKERS, len(jobs))
    walked = _run(jobs, processes)
    trials, ticks = sum(w.trials for w in walked), sum(w.ticks for w in walked)
    seconds, cpu_s = time.monotonic() - began, sum(w.cpu_s for w in walked)
    return DemoStudy(study_id, study_name, study_seed, states, trials, ticks, seconds, cpu_s, processes)


def _run(jobs: list[Job], workers: int) -> list[Walked]:
    """Every job's result, ``workers`` at a time (in this process for one)."""
    if workers == 1:
        return [run(job) for job in jobs]
    with no_main_module():
        pool = PROCESSES.Pool(workers)
    with pool:
        return pool.map(run, jobs, chunksize=1)


def _timeouts(db: Session, study: Study, finishing: list[Participant]) -> set[tuple[str, str]]:
    """The (code, step key) of the recorded trials that run out of time: a few, drawn
    from the study's seed, slow conditions likelier (in proportion to the squared mean time)."""
    candidates, weights = [], []
    conditions = CONDITIONS[study.preset]
    for participant in finishing:
        for step in participant_plan(db, participant):
            if step.trial_kind == "recorded":
                candidates.append((participant.code, step.key))
                weights.append(conditions[(str(step.system), str(step.task))].time_s ** 2)
    count = max(1, round(TIMEOUT_SHARE * len(candidates)))
    rng = np.random.default_rng(derive_seed(study.seed, "demo", "timeouts"))
    chosen = rng.choice(len(candidates), size=count, replace=False, p=np.array(weights) / sum(weights))
    return {candidates[i] for i in chosen.tolist()}
