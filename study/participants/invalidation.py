"""Marking a trial invalid (the participant's robot did something it should not, they
were interrupted in the room, the experimenter saw a fault) and queueing its step to
run again.

Only a finished practice or recorded trial (success or timeout: the ends that
completed its step) can be marked invalid. It keeps its tick log, events and
metrics; its outcome becomes "invalidated" and ``outcome_reason`` the reason, and
the export keeps it. Its step is queued (``Participant.redo_steps``): it becomes the
participant's next step, before the plan goes on (the rules are in
:mod:`study.participants.participant_state`), and runs as the next attempt with a
new seed. A finished participant becomes active again with the queued step. A
participant who has left, or whose study is closed, runs nothing more: the trial is
marked invalid and nothing is queued.
"""

from __future__ import annotations

from sqlmodel import Session

from study.accounts.audit import record
from study.free_text import check_free_text
from study.participants.actions import ActionError, Actor, hold_participant
from study.participants.enrolment import LEFT_STATUSES
from study.participants.participant_state import study_of
from study.participants.trials import ADVANCING_OUTCOMES
from study.storage.tables import Participant, Trial
from study.storage.transaction import committed

REASON_MAX = 1000
"""The longest reason for marking a trial invalid [characters]."""
INVALIDATED_KINDS = ("practice", "recorded")
"""Trials of these kinds can be marked invalid (a tutorial's free practice completes nothing)."""


def invalidate_trial(session: Session, trial_id: int, reason: str, *, actor: Actor) -> Trial:
    """Mark trial ``trial_id`` invalid for ``reason`` (required: 1 to
    :data:`REASON_MAX` characters) and queue its step again (see the module).
    Audited as ``trial.invalidate`` with the outcome before and after, the step
    queued (or None) and the reason."""
    trimmed = reason.strip() if isinstance(reason, str) else ""
    if not 1 <= len(trimmed) <= REASON_MAX:
        raise ActionError(f"reason: 1 to {REASON_MAX} characters saying why the trial is invalid")
    check_free_text("reason", trimmed)
    with committed(session):
        trial = session.get(Trial, trial_id)
        if trial is None:
            raise ActionError(f"no trial has id {trial_id}")
        participant = session.get(Participant, trial.participant_id)
        assert participant is not None  # the foreign key
        hold_participant(session, participant)
        session.refresh(trial)
        if trial.outcome == "invalidated":
            raise ActionError(f"trial {trial.id} is marked invalid already ({trial.outcome_reason})")
        if trial.kind not in INVALIDATED_KINDS or trial.outcome not in ADVANCING_OUTCOMES:
            raise ActionError(
                f"trial {trial.id} is a {trial.kind} trial that is {trial.outcome}: only a finished "
                f"({' or '.join(ADVANCING_OUTCOMES)}) {' or '.join(INVALIDATED_KINDS)} trial can be "
                "marked invalid"
            )
        before = {"outcome": trial.outcome, "outcome_reason": trial.outcome_reason}
        trial.outcome = "invalidated"
        trial.outcome_reason = trimmed
        session.add(trial)
        queued = _queue(session, participant, trial.step_key)
        record(
            session,
            actor=actor,
            action="trial.invalidate",
            study_id=participant.study_id,
            participant=participant,
            trial_id=trial.id,
            before=before,
            after={"outcome": "invalidated", "queued": queued, "redo_steps": list(participant.redo_steps)},
            reason=trimmed,
        )
    return trial


def _queue(session: Session, participant: Participant, step_key: str) -> str | None:
    """Queue ``step_key`` for the participant; the key, or None when nothing is queued."""
    if participant.status in LEFT_STATUSES or study_of(session, participant).closed_at is not None:
        return None
    if step_key not in participant.redo_steps:
        participant.redo_steps = [*participant.redo_steps, step_key]
    if participant.status == "finished":
        participant.status = "active"
        participant.finished_at = None
    session.add(participant)
    return step_key
