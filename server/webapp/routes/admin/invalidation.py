"""Marking a finished trial invalid (a reason is required), which queues its step to
run again: the participant page's form beside each trial and the JSON. Audited by
study.participants.invalidation."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Body, Form, Request
from fastapi.responses import Response
from pydantic import Field
from sqlmodel import Session

from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.forms import not_found, participant_url, redirect, unprocessable
from server.webapp.routes.admin.ids import RowId
from server.webapp.routes.admin.participant_page import StrictBody, refused
from server.webapp.security import CurrentExperimenter, admin_router
from study.errors import StudyError
from study.participants.actions import ActionError
from study.participants.invalidation import INVALIDATED_KINDS, REASON_MAX, invalidate_trial
from study.participants.trials import ADVANCING_OUTCOMES
from study.storage.tables import Participant, Study, Trial

router = admin_router(tags=["admin: participants"])


def _trial_owner(session: Session, trial_id: int) -> tuple[Trial, Study, Participant]:
    with not_found():
        trial = session.get(Trial, trial_id)
        if trial is None:
            raise ActionError(f"no trial has id {trial_id}")
        participant = session.get(Participant, trial.participant_id)
        assert participant is not None  # the foreign key
        study = session.get(Study, participant.study_id)
        assert study is not None  # the foreign key
    return trial, study, participant


@router.post("/admin/trials/{trial_id}/invalidate", include_in_schema=False)
def invalidate_form(
    request: Request,
    trial_id: RowId,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    reason: Annotated[str, Form()] = "",
) -> Response:
    """Mark a finished trial invalid (a reason is required) and queue its step again."""
    trial, study, participant = _trial_owner(session, trial_id)
    try:
        invalidate_trial(session, trial_id, reason, actor=experimenter)
    except StudyError as error:
        session.refresh(trial)
        # Said beside the trial's form, or at the top when the trial has no form
        # (already invalid, say: the browser resent the form; or a free practice).
        has_form = trial.kind in INVALIDATED_KINDS and trial.outcome in ADVANCING_OUTCOMES
        where = f"invalidate-{trial_id}" if has_form else "page"
        message = f"Trial {trial_id} was not marked invalid: {error}." if not has_form else str(error)
        return refused(request, session, trials, study, participant, where, message, invalid_reason=reason)
    session.refresh(participant)
    queued = (
        f"its step {trial.step_key} runs again next"
        if trial.step_key in participant.redo_steps
        else "nothing is queued (the participant has left, or the study is closed)"
    )
    url = participant_url(participant.study_id, participant.code)
    return redirect(request, f"{url}#trials", f"Trial {trial_id} is marked invalid; {queued}.")


class ReasonBody(StrictBody):
    reason: str = Field(max_length=REASON_MAX * 2)


@router.post("/api/admin/trials/{trial_id}/invalidate")
def invalidate_api(
    trial_id: RowId,
    body: Annotated[ReasonBody, Body()],
    session: DatabaseDep,
    experimenter: CurrentExperimenter,
) -> dict[str, Any]:
    """Mark a finished trial invalid and queue its step again; the participant's queue."""
    _, _, participant = _trial_owner(session, trial_id)
    with unprocessable():
        trial = invalidate_trial(session, trial_id, body.reason, actor=experimenter)
    session.refresh(participant)
    return {"trial": trial.id, "outcome": trial.outcome, "redo_steps": list(participant.redo_steps)}
