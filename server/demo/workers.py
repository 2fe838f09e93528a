"""Simulated participants walked in processes of their own, a few at once.

Each participant's walk is independent of the others' (its draws come from the
study's seed and its code), so they can be walked side by side: a worker process
opens the study's database on its own engine and Recorder and walks the
participants it is given. Making and storing a log is Python work for the most part
(a finished participant of the user study is some 190 000 ticks to encode, store,
read back and measure), so processes, not threads."""

from __future__ import annotations

import gc
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from sqlmodel import Session

from server.demo.profiles import CONDITIONS
from server.demo.walk import Walked, Walker, walk_as
from server.trials.recorder import Recorder
from study.storage.database import make_engine
from study.storage.tables import Participant, Study

GC_THRESHOLDS = (100_000, 50, 100)
"""The cyclic collector's thresholds while participants are walked (Python's: 700, 10,
10). A walk makes millions of small lists and dicts (tick records) that live until
their trial is stored; at the default the collector scans them again and again, which
doubled the demo's time (measured: 38 s against 18 s for four participants)."""


@dataclass(frozen=True)
class Job:
    """Walk participant ``participant_id`` of study ``study_id`` (on the database at
    ``url``) into ``state``; ``timeouts`` are the study's (code, step key) that run out
    of time, ``grace_s`` the reconnect grace an interruption's reason names [s]."""

    url: str
    study_id: int
    participant_id: int
    state: str
    timeouts: frozenset[tuple[str, str]]
    grace_s: float


def run(job: Job) -> Walked:
    """Do ``job`` (in this process): what it stored, and the CPU time of this process
    (its Recorder's thread too) it took."""
    began_s = time.process_time()
    engine = make_engine(job.url)
    recorder = Recorder(engine)
    try:
        with fewer_collections(), Session(engine) as db:
            study = db.get(Study, job.study_id)
            participant = db.get(Participant, job.participant_id)
            assert study is not None  # made by the caller
            assert participant is not None
            walker = Walker(
                db, recorder, study, CONDITIONS[study.preset], timeouts=set(job.timeouts), grace_s=job.grace_s
            )
            walk_as(walker, participant, job.state)
            walker.walked.cpu_s = time.process_time() - began_s
            return walker.walked
    finally:
        recorder.close()
        engine.dispose()


@contextmanager
def fewer_collections() -> Iterator[None]:
    before = gc.get_threshold()
    gc.set_threshold(*GC_THRESHOLDS)
    try:
        yield
    finally:
        gc.set_threshold(*before)
