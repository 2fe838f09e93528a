"""Where every participant of a study is, for the experimenter (real system names):
their current step and its place in the plan, the block and trial, the trial
running now, and when they were last seen."""

from __future__ import annotations

from dataclasses import dataclass

from sqlmodel import Session, col, select

from study.participants.participant_state import current_of, plan_of, step_number
from study.protocol.flow import Step
from study.storage.tables import Participant, Study, Trial


@dataclass(frozen=True)
class Progress:
    """One participant's place: ``step`` (their current step, real names), ``number``
    (its place in the plan, from 1: :func:`~study.participants.participant_state.step_number`)
    of ``total``, and their ``running`` trial."""

    participant: Participant
    step: Step
    number: int
    total: int
    running: Trial | None

    @property
    def redoing(self) -> bool:
        """Whether the current step is one queued again (after an invalid trial)."""
        return self.step.key in self.participant.redo_steps


def progress_of(session: Session, study: Study) -> list[Progress]:
    """Every participant of ``study``, by code (enrolment order)."""
    participants = list(
        session.exec(
            select(Participant).where(col(Participant.study_id) == study.id).order_by(col(Participant.id))
        )
    )
    running = _running(session, study)
    return [_progress(study, participant, running) for participant in participants]


def progress_of_one(session: Session, study: Study, participant: Participant) -> Progress:
    """One participant's place (see :func:`progress_of`)."""
    return _progress(study, participant, _running(session, study))


def _running(session: Session, study: Study) -> dict[int, Trial]:
    running = session.exec(
        select(Trial)
        .join(Participant, col(Participant.id) == col(Trial.participant_id))
        .where(col(Participant.study_id) == study.id, col(Trial.outcome) == "running")
    )
    return {trial.participant_id: trial for trial in running}


def _progress(study: Study, participant: Participant, running: dict[int, Trial]) -> Progress:
    steps = plan_of(study, participant)
    trial = running.get(participant.id) if participant.id is not None else None
    step = current_of(steps, participant, trial)
    return Progress(participant, step, step_number(steps, step), len(steps), trial)
