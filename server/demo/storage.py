"""A simulated trial's log stored the way a live trial's is, and its end.

The records go into ``Ticks`` batches with their events (study.ticklog.events_of,
the start in batch 0, a timeout at the last record), which the live path's writer,
the :class:`~server.trials.recorder.Recorder`, commits; the trial's metrics are then
computed from the stored log as the trial runner computes them, and its end stored
with ``finish_trial``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from sqlmodel import Session

from server.live.trial_log import TrialSpec, trial_batch
from server.trials.recorder import Recorder
from server.trials.runner import FLUSH_TIMEOUT_S, stored_metrics
from study.errors import StudyError
from study.participants.progress import finish_trial
from study.storage.tables import Trial

BATCH_TICKS = 1000
"""Ticks per stored batch of a simulated trial: 10 s. A live trial's batches hold what
its session ran in 0.25 s (LOG_BATCH_S, about 25 ticks), which is the latency bound
of a live log, of no use here; the format and the readers are the same, and batches of
1000 encode twice as fast and take forty times fewer transactions."""


class DemoStorageError(StudyError):
    """A simulated trial's log could not be stored."""


def store_trial(
    db: Session,
    recorder: Recorder,
    spec: TrialSpec,
    records: Sequence[dict[str, Any]],
    outcome: str,
    *,
    reason: str | None = None,
) -> Trial:
    """Store ``records`` (the trial's log from tick 0) through ``recorder``, then end the
    trial with ``outcome`` and the metrics of its stored log."""
    previous: dict[str, Any] | None = None
    for seq, first in enumerate(range(0, len(records), BATCH_TICKS)):
        batch = list(records[first : first + BATCH_TICKS])
        last = first + BATCH_TICKS >= len(records)
        timed_out = last and outcome == "timeout"
        recorder.put(
            trial_batch(spec, seq, batch, previous, timed_out=timed_out, first_tick_s=time.monotonic())
        )
        previous = batch[-1]
    if not recorder.flush(FLUSH_TIMEOUT_S) or recorder.failed:
        raise DemoStorageError(f"trial {spec.trial_id}: its log could not be stored (see the log above)")
    metrics, ticks = stored_metrics(db, spec.trial_id)
    return finish_trial(db, spec.trial_id, outcome, metrics, reason=reason, ticks=ticks)
