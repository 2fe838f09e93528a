"""Where a participant is: the participant a link belongs to, their plan, their
current step and their running trial, and the rules every write of the flow
shares (a participant who left changes nothing; only the current step can be
done; doing it moves them on).

``Participant.step`` is the index of the participant's place in their plan
(:func:`study.protocol.flow.plan` of the study's stored protocol and their system and task
orders): the state is only in the database.

Steps queued again (``Participant.redo_steps``, by an experimenter who marked one of
their trials invalid, :mod:`study.participants.invalidation`) come first: the first
queued step is the current step, ahead of the plan, except while a trial of the
plan's step is running (that trial ends first; the page then reloads into the queued
step). A queued step is done when its new trial ends with success or timeout; then
the next queued one comes, and after the last the plan goes on where it was.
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
    """The participant has withdrawn or been excluded, or their study is closed: their
    link changes nothing any more."""


STUDY_CLOSED = "this study is closed: this link changes nothing any more"
"""What a participant of a closed study is told (it names neither the study nor a system)."""


class StudyNotOpenError(StepError):
    """The study has no contact for its consent page yet, and the participant has not
    consented: nobody consents without knowing whom to write to."""


NOT_OPEN = (
    "this study is not open yet: the experimenter has still to give the contact that its consent "
    "page names; try the link again later"
)
"""What a participant is told at a link of a study not open yet (it names neither the study nor a system)."""


def participant_by_token(session: Session, token: str) -> Participant:
    """The participant whose link carries ``token``."""
    participant = session.exec(select(Participant).where(col(Participant.token) == token)).first()
    if participant is None:
        raise UnknownParticipantError("This link is not valid: no participant has it")
    return participant


def participant_by_link(session: Session, token: str) -> Participant:
    """The participant whose link carries ``token``, as their link finds them: one who has
    left the study (withdrawn, excluded) is no participant of a link any more
    (UnknownParticipantError, as for a token nobody has). So no answer to a link tells a
    closed link from a wrong one, in words or in time: both are one query on the token,
    then the same refusal (docs/security.md)."""
    participant = participant_by_token(session, token)
    if participant.status in LEFT_STATUSES:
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
    steps = participant_plan(session, participant)
    return current_of(steps, participant, running_trial(session, participant))


def current_of(steps: list[Step], participant: Participant, running: Trial | None) -> Step:
    """The participant's current step in ``steps`` (their plan), given their ``running``
    trial: the first queued step, unless a trial of the plan's step is running."""
    planned = steps[participant.step]
    if not participant.redo_steps or (running is not None and running.step_key == planned.key):
        return planned
    return step_by_key(steps, participant.redo_steps[0])


def step_number(steps: list[Step], step: Step) -> int:
    """The place of ``step`` in ``steps`` (the participant's plan), from 1: the "Step 7
    of 53" of the participant's page, the experimenter's pages and the export's
    ``step``. A step queued again (after an invalid trial) shows its own place."""
    return steps.index(step) + 1


def step_by_key(steps: list[Step], key: str) -> Step:
    """The step of ``steps`` with ``key``; the error names the keys there are."""
    for step in steps:
        if step.key == key:
            return step
    raise StepError(f"no step has key {key!r}; the steps: {', '.join(step.key for step in steps)}")


def running_trial(session: Session, participant: Participant) -> Trial | None:
    """The participant's trial that is running now, if any (at most one is)."""
    return session.exec(
        select(Trial).where(col(Trial.participant_id) == participant.id, col(Trial.outcome) == "running")
    ).first()


def refuse_if_left(participant: Participant, study: Study) -> None:
    """Raise :class:`ParticipantClosedError` if the participant has left the study, or
    the study is closed."""
    if participant.status in LEFT_STATUSES:
        raise ParticipantClosedError(
            f"participant {participant.code} is {participant.status}: this link changes nothing any more"
        )
    if study.closed_at is not None:
        raise ParticipantClosedError(STUDY_CLOSED)


def awaiting_contact(participant: Participant, study: Study) -> bool:
    """Whether the participant's link is not open yet: their study has no contact
    (``Study.contact``) and they have not consented. A participant who consented
    before studies had a contact (a study older than migration 0005) goes on."""
    return study.contact is None and participant.consented_at is None


def refuse_if_not_open(participant: Participant, study: Study) -> None:
    """Raise :class:`StudyNotOpenError` while :func:`awaiting_contact`."""
    if awaiting_contact(participant, study):
        raise StudyNotOpenError(NOT_OPEN)


def require_current(current: Step, key: str) -> Step:
    """``current`` if ``key`` is its key; else a :class:`StepError` naming the current step."""
    if key != current.key:
        raise StepError(
            f"the step asked for is not the current one; the current step is {current.key!r} ({current.kind})"
        )
    return current


def move_on(participant: Participant, steps: list[Step], done: str, now: datetime) -> bool:
    """The participant has done step ``done``: the first queued step (it leaves the
    queue), or the plan's step (the plan moves on); ``now`` UTC. They are finished
    when the plan is at its finish and nothing is queued. Returns whether ``done`` was
    either (a trial of another step moves nothing)."""
    if participant.redo_steps and participant.redo_steps[0] == done:
        participant.redo_steps = participant.redo_steps[1:]
    elif steps[participant.step].key == done:
        participant.step += 1
    else:
        return False
    if participant.status == "enrolled":
        participant.status = "active"
    if not participant.redo_steps and steps[participant.step].kind == "finish":
        participant.status = "finished"
        participant.finished_at = now
    return True


def row_id(row: Participant | Trial) -> int:
    """The id of a row that has been flushed or loaded."""
    assert row.id is not None
    return row.id
