"""One participant, for the experimenter: their link (copyable, with a QR code), where
they are, their input settings, their trials (replay, mark invalid), notes, and
withdrawing, excluding or deleting their data; their progress as JSON. The page's
forms post to their own modules (input_settings, leaving, notes, invalidation), which
show the page again with the reason next to the form when a change cannot be made."""

from __future__ import annotations

import json
from typing import Any

from fastapi import Request, status
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict
from sqlmodel import Session, col, select

from server.trials.runner import TrialRunner
from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.forms import find_participant, page, participant_link, qr_svg
from server.webapp.routes.admin.ids import RowId
from server.webapp.routes.admin.progress import progress_public
from server.webapp.security import admin_router
from study.participants.invalidation import INVALIDATED_KINDS, REASON_MAX
from study.participants.notes import notes_of
from study.participants.overview import progress_of_one
from study.participants.participant_state import participant_plan
from study.participants.steps import MAX_DEAD_ZONE
from study.participants.trials import ADVANCING_OUTCOMES
from study.protocol.flow import system_labels
from study.storage.tables import NOTE_TEXT_MAX, Participant, Study, Trial

router = admin_router(tags=["admin: participants"])

PARTICIPANT_PATH = "/admin/studies/{study_id}/participants/{code}"
API_PATH = "/api/admin/studies/{study_id}/participants/{code}"


class StrictBody(BaseModel):
    """A JSON body of the participant's actions: a key it does not know is refused."""

    model_config = ConfigDict(extra="forbid")


def _trials(session: Session, participant: Participant) -> list[Trial]:
    return list(
        session.exec(select(Trial).where(col(Trial.participant_id) == participant.id).order_by(col(Trial.id)))
    )


def _context(
    request: Request,
    session: Session,
    trials: TrialRunner,
    study: Study,
    participant: Participant,
    **extra: Any,
) -> dict[str, Any]:
    link = participant_link(request, participant)
    progress = progress_public(request, trials, progress_of_one(session, study, participant))
    return {
        "study": study,
        "participant": participant,
        "progress": progress,
        "link": link,
        "qr": None if participant.data_deleted_at else qr_svg(link, f"QR code of {participant.code}'s link"),
        "labels": system_labels(participant.system_order),
        "plan_length": len(participant_plan(session, participant)),
        "trials": _trials(session, participant),
        "invalidatable_kinds": INVALIDATED_KINDS,
        "finished_outcomes": ADVANCING_OUTCOMES,
        "notes": notes_of(session, participant),
        "values": {
            "dead_zone": participant.dead_zone,
            "speed_scale": participant.speed_scale,
            "mapping": "" if participant.mapping is None else json.dumps(participant.mapping, indent=1),
        },
        "max_dead_zone": MAX_DEAD_ZONE,
        "note_max": NOTE_TEXT_MAX,
        "reason_max": REASON_MAX,
        "left": participant.status in ("withdrawn", "excluded"),
        "deleted": participant.data_deleted_at is not None,
        "errors": {},
        **extra,
    }


@router.get(PARTICIPANT_PATH, include_in_schema=False)
def participant_page(
    request: Request, study_id: RowId, code: str, session: DatabaseDep, trials: TrialsDep
) -> Response:
    """A participant: link and QR code, progress, input settings, trials, notes, actions."""
    study, participant = find_participant(session, study_id, code)
    return page(request, "admin/participant.html", _context(request, session, trials, study, participant))


def refused(
    request: Request,
    session: Session,
    trials: TrialRunner,
    study: Study,
    participant: Participant,
    form: str,
    error: str,
    **extra: Any,
) -> Response:
    """The participant's page again (422) with ``error`` beside the form ``form``: nothing changed."""
    session.refresh(participant)
    context = _context(request, session, trials, study, participant, errors={form: error}, **extra)
    return page(request, "admin/participant.html", context, status.HTTP_422_UNPROCESSABLE_CONTENT)


@router.get(API_PATH)
def participant_api(
    request: Request, study_id: RowId, code: str, session: DatabaseDep, trials: TrialsDep
) -> dict[str, Any]:
    """One participant's progress (as in the study's list)."""
    study, participant = find_participant(session, study_id, code)
    return progress_public(request, trials, progress_of_one(session, study, participant))
