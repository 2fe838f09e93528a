"""Closing a study: it enrols nobody any more, and its participants' links say that
it is closed and change nothing (:func:`study.participants.participant_state.refuse_if_left`).
What was stored stays, for the export and the results."""

from __future__ import annotations

from sqlmodel import Session

from study.accounts.audit import record
from study.participants.actions import ActionError, Actor, iso, running_trials_of_study
from study.participants.trials import end_trial
from study.storage.tables import Study, utc_now
from study.storage.transaction import committed, lock_study

CLOSED_REASON = "the study was closed"
"""The outcome reason of a trial still running when its study closes (it ends as abandoned)."""


def close_study(session: Session, study: Study, *, actor: Actor) -> Study:
    """Close ``study`` now; a trial still running ends as abandoned. Audited as
    ``study.close`` (closed_at before and after, and the trials it ended). A study
    closes once: closing it again is refused."""
    with committed(session):
        lock_study(session, study)
        if study.closed_at is not None:
            raise ActionError(f"study {study.id} has been closed since {iso(study.closed_at)}")
        assert study.id is not None  # a stored row
        now = utc_now()
        running = running_trials_of_study(session, study.id)
        for trial in running:
            end_trial(session, trial, "abandoned", now, reason=CLOSED_REASON)
        study.closed_at = now
        session.add(study)
        record(
            session,
            actor=actor,
            action="study.close",
            study_id=study.id,
            before={"closed_at": None},
            after={"closed_at": iso(now), "abandoned_trials": [trial.id for trial in running]},
        )
    return study
