"""A participant's progress as the experimenter's pages and JSON show it (real system
names), and every participant's progress of a study as JSON."""

from __future__ import annotations

from typing import Any

from fastapi import Request

from server.trials.runner import TrialRunner
from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.forms import find_study, participant_link
from server.webapp.routes.admin.ids import RowId
from server.webapp.security import admin_router
from study.participants.actions import iso
from study.participants.overview import Progress, progress_of
from study.protocol.flow import system_labels

router = admin_router(tags=["admin: studies"])


def progress_public(request: Request, trials: TrialRunner, row: Progress) -> dict[str, Any]:
    """One participant's progress as JSON (and as the study page's table reads it)."""
    participant = row.participant
    step = row.step
    running = row.running
    return {
        "code": participant.code,
        "status": participant.status,
        "slot": participant.slot,
        "system_order": list(participant.system_order),
        "labels": system_labels(participant.system_order),
        "task_order": list(participant.task_order),
        "number": row.number,
        "total": row.total,
        "step": {
            "key": step.key,
            "kind": step.kind,
            "block": step.block,
            "system": step.system,
            "task": step.task,
            "trial_kind": step.trial_kind,
            "index": step.index,
        },
        "redo_steps": list(participant.redo_steps),
        "redoing": row.redoing,
        "trial": None if running is None else {"id": running.id, "attempt": running.attempt},
        "live": trials.runs(running),
        "last_seen_at": iso(participant.last_seen_at),
        "data_deleted": participant.data_deleted_at is not None,
        "link": participant_link(request, participant),
    }


@router.get("/api/admin/studies/{study_id}/participants")
def participants_api(
    request: Request, study_id: RowId, session: DatabaseDep, trials: TrialsDep
) -> list[dict[str, Any]]:
    """Every participant's progress: status, step (number of total; block, system,
    task, trial), steps queued again, the running trial, live or not, last seen, link."""
    study = find_study(session, study_id)
    return [progress_public(request, trials, row) for row in progress_of(session, study)]
