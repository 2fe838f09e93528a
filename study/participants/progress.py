"""The participant flow on the database, in one place for its callers (the
participant API and pages, the trial runner): where a participant is
(:mod:`study.participants.participant_state`), what their page shows (:mod:`study.participants.view`),
completing a step (:mod:`study.participants.steps`) and a trial's life (:mod:`study.participants.trials`).

The state machine's rules:

- Reopening the link at any time returns the exact step (the state is only in
  the database: ``Participant.step``).
- A step is completed by submitting its answers, validated first; a bad one
  changes nothing. A submit for a step already done stores nothing and returns
  the current view (a double submit stores one response); any other step that
  is not the current one is a :class:`~study.errors.StepError`.
- A trial step is done when its trial ends with success or timeout; an
  interrupted trial runs again as attempt + 1 with a new seed.
- Every write is one transaction that first locks the participant's row (an
  UPDATE of ``last_seen_at``): two writes at once, from two tabs or two server
  workers, take turns, and the second sees the first's result.
- The view is blind: systems appear only by their labels (System A, B, …).
- A study opens its links once it has a contact for its consent page: until then
  no participant who has not consented can do a step
  (:func:`~study.participants.participant_state.awaiting_contact`).
"""

from study.participants.participant_state import (
    ParticipantClosedError,
    StudyNotOpenError,
    UnknownParticipantError,
    awaiting_contact,
    current_step,
    participant_by_link,
    participant_by_token,
    participant_plan,
    running_trial,
)
from study.participants.steps import check_step, complete_step
from study.participants.trials import TrialError, finish_trial, interrupt_running, start_trial
from study.participants.view import DescribeTask, view

__all__ = [
    "DescribeTask",
    "ParticipantClosedError",
    "StudyNotOpenError",
    "TrialError",
    "UnknownParticipantError",
    "awaiting_contact",
    "check_step",
    "complete_step",
    "current_step",
    "finish_trial",
    "interrupt_running",
    "participant_by_link",
    "participant_by_token",
    "participant_plan",
    "running_trial",
    "start_trial",
    "view",
]
