"""A study's page: its settings while they can change, the consent page's contact
(without which its links do not open), its participants and their progress, adding
participants, closing it. The forms it carries post to their own modules
(study_settings, contact, enrolling, closing), which show the page again with the
reason next to the form when a change cannot be made."""

from __future__ import annotations

from typing import Any

from fastapi import Request, status
from fastapi.responses import Response
from sqlmodel import Session

from server.trials.runner import TrialRunner
from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.forms import find_study, page
from server.webapp.routes.admin.ids import RowId
from server.webapp.routes.admin.progress import progress_public
from server.webapp.security import admin_router
from study.participants.consent_contact import CONTACT_EXAMPLE
from study.participants.enrolment import MAX_PARTICIPANTS
from study.participants.overview import progress_of
from study.participants.study_settings import TASK_ORDERS, settings_editable
from study.protocol.presets import Preset, StudySettings
from study.storage.tables import CONTACT_MAX, Study

router = admin_router(tags=["admin: studies"])

SETTING_LABELS = {
    "alpha_deg": ("Rotation reach alpha [°]", "Point and Go's position-controlled rotation (paper: 45°)."),
    "linear_speed_m_s": ("Pinch speed cap [m/s]", "Every system's translation speed limit."),
    "angular_speed_rad_s": ("Angular speed cap [rad/s]", "Every system's rotation speed limit."),
    "trial_time_limit_s": ("Trial time limit [s]", "A trial ends as a timeout after this much time."),
    "pause_threshold_s": ("Pause threshold [s]", "Shortest stick-at-rest time counted as a pause."),
    "start_noise": ("Noisy start pose", "Trials start from the scene's noisy start pose."),
    "task_order": ("Task order", "paper: the preset's order; shuffled: drawn for each participant."),
}
"""Each setting's label and hint on the settings form (keys of Study.settings)."""
FLOAT_SETTINGS = tuple(
    name for name, field in StudySettings.model_fields.items() if field.annotation is float
)
BOOL_SETTINGS = tuple(name for name, field in StudySettings.model_fields.items() if field.annotation is bool)


def study_context(
    request: Request, session: Session, trials: TrialRunner, study: Study, **extra: Any
) -> dict[str, Any]:
    """What the study's page shows; ``extra`` overrides (a form's errors and values)."""
    refusal = settings_editable(session, study)
    preset = Preset.from_protocol(study.protocol)
    return {
        "study": study,
        "preset": preset,
        "participants": [progress_public(request, trials, row) for row in progress_of(session, study)],
        "editable": refusal is None,
        "not_editable": refusal,
        "setting_labels": SETTING_LABELS,
        "float_settings": FLOAT_SETTINGS,
        "bool_settings": BOOL_SETTINGS,
        "task_orders": TASK_ORDERS,
        "values": dict(study.settings),
        "max_participants": MAX_PARTICIPANTS,
        "contact_max": CONTACT_MAX,
        "contact_example": CONTACT_EXAMPLE,
        "contact_text": study.contact or "",
        "errors": {},
        "invalid": [],
        **extra,
    }


@router.get("/admin/studies/{study_id}", include_in_schema=False)
def study_page(request: Request, study_id: RowId, session: DatabaseDep, trials: TrialsDep) -> Response:
    """A study: its settings, its participants and their progress, its links."""
    study = find_study(session, study_id)
    return page(request, "admin/study.html", study_context(request, session, trials, study))


def study_error(
    request: Request, session: Session, trials: TrialRunner, study: Study, form: str, error: str, **extra: Any
) -> Response:
    """The study's page again (422) with ``error`` beside the form ``form``: nothing changed."""
    session.refresh(study)
    context = study_context(request, session, trials, study, errors={form: error}, **extra)
    return page(request, "admin/study.html", context, status.HTTP_422_UNPROCESSABLE_CONTENT)
