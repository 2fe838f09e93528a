"""Where a participant is: the participant a link belongs to, their plan, their
current step and their running trial, and the rules every write of the flow
shares (a participant who left changes nothing; only the current step can be
done; doing it moves them on).

``Participant.step`` is the index of the current step in the participant's plan
(:func:`study.protocol.flow.plan` of the study's stored protocol and their system and task
orders): the state is only in the database.
"""

from __future__ import annotations

from datetime import datetime

from sqlmodel import Session, col, select

from study.errors import StepError, StudyError
from study.participants.enrolment import LEFT_STATUSES
from study.protocol.flow import Step, plan
from study.protocol.presets import Preset
from study.storage.tables import Participant, Study, Trial


class UnknownParticipantError(StudyError, LookupError):
    """No participant has this link token."""


class ParticipantClosedError(StepError):
    """The participant has withdrawn or been excluded: their link changes nothing any more."""


def participant_by_token(session: Session, token: str) -> Participant:
    """The participant whose link carries ``token``."""
    participant = session.exec(select(Participant).where(col(Participant.token) == token)).first()
    if participant is None:
        raise UnknownParticipantError("This link is not valid: no participant has it")
    return participant


def study_of(session: Session, participant: Participant) -> Study:
    """The study the participant is enrolled in."""
    study = session.get(Study, participant.study_id)
    assert study is not None  # the foreign key
    return study


def plan_of(study: Study, participant: Participant) -> list[Step]:
    """Every step of the participant's session, from the study's stored protocol."""
    return plan(Preset.from_protocol(study.protocol), participant.system_order, participant.task_order)


def participant_plan(session: Session, participant: Participant) -> list[Step]:
    """Every step of the participant's session, in order."""
    return plan_of(study_of(session, participant), participant)


def current_step(session: Session, participant: Participant) -> Step:
    """The step the participant is at (with real system names: the experimenter's view)."""
    return participant_plan(session, participant)[participant.step]


def running_trial(session: Session, participant: Participant) -> Trial | None:
    """The participant's trial that is running now, if any (at most one is)."""
    return session.exec(
        select(Trial).where(col(Trial.participant_id) == participant.id, col(Trial.outcome) == "running")
    ).first()


def refuse_if_left(participant: Participant) -> None:
    """Raise :class:`ParticipantClosedError` if the participant has left the study."""
    if participant.status in LEFT_STATUSES:
        raise ParticipantClosedError(
            f"participant {participant.code} is {participant.status}: this link changes nothing any more"
        )


def require_current(steps: list[Step], at: int, key: str) -> Step:
    """Step ``key`` if it is ``steps[at]``, the current one; else a :class:`StepError` naming that one."""
    step = steps[at]
    if key != step.key:
        raise StepError(
            f"step {key!r} is not the current step; the current step is {step.key!r} ({step.kind})"
        )
    return step


def advance(participant: Participant, steps: list[Step], now: datetime) -> None:
    """Move the participant on to the next step (finished when it is the finish; ``now`` UTC)."""
    participant.step += 1
    if participant.status == "enrolled":
        participant.status = "active"
    if steps[participant.step].kind == "finish":
        participant.status = "finished"
        participant.finished_at = now


def row_id(row: Participant | Trial) -> int:
    """The id of a row that has been flushed or loaded."""
    assert row.id is not None
    return row.id
