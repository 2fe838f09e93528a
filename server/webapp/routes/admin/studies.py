"""The experimenter's studies: the list, and a new study from a preset; the list as
JSON under /api/admin.

Every form posts, then redirects to a page that says what was done
(POST-redirect-GET); a change that cannot be made is said next to its form, with
nothing changed (422). Every change is audited (study.participants: one
transaction for the change and its audit entry).
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Form, Request, status
from fastapi.responses import Response
from sqlmodel import Session, col, func, select

from controllers import SYSTEM_NAMES
from server.protocols import runnable
from server.webapp.deps import DatabaseDep
from server.webapp.routes.admin.forms import page, redirect, study_url, whole_number
from server.webapp.security import CurrentExperimenter, admin_router
from study.errors import StudyError
from study.participants.actions import iso
from study.participants.enrolment import MAX_PARTICIPANTS, create_study
from study.protocol.counterbalance import williams_square
from study.protocol.presets import MAIN_PRESET, PRESET_NAMES, Preset, load_preset
from study.storage.tables import Participant, Study

router = admin_router(tags=["admin: studies"])


# ---- what the pages and the API show ----


def _preset_choices() -> list[dict[str, Any]]:
    choices = []
    for name in PRESET_NAMES:
        preset = load_preset(name)
        try:
            usable: Preset | None = runnable(preset)
            problem = None
        except StudyError as error:
            usable, problem = None, str(error)
        systems = usable.system_names if usable is not None else ()
        choices.append(
            {
                "name": name,
                "title": preset.title,
                "description": preset.description,
                "version": preset.version,
                "systems": systems,
                "tasks": preset.task_names,
                "orders": len(williams_square(len(systems))) if systems else 0,
                "problem": problem,
            }
        )
    return choices


def _counts(session: Session) -> dict[int, dict[str, int]]:
    counts: dict[int, dict[str, int]] = {}
    tally = select(Participant.study_id, Participant.status, func.count()).group_by(
        col(Participant.study_id), col(Participant.status)
    )
    for study_id, status_name, n in session.exec(tally):
        counts.setdefault(study_id, {})[status_name] = n
    return counts


def _study_public(study: Study, counts: dict[str, int]) -> dict[str, Any]:
    return {
        "id": study.id,
        "name": study.name,
        "preset": study.preset,
        "preset_version": study.preset_version,
        "demo": study.demo,
        "created_at": study.created_at.isoformat(),
        "closed_at": iso(study.closed_at),
        "contact": study.contact,
        "settings": study.settings,
        "participants": counts,
    }


# ---- the pages ----


@router.get("/admin/", include_in_schema=False)
def studies_page(request: Request, session: DatabaseDep) -> Response:
    """Every study, newest first, with its participants by status."""
    counts = _counts(session)
    studies = session.exec(select(Study).order_by(col(Study.id).desc())).all()
    rows = [_study_public(study, counts.get(study.id or 0, {})) for study in studies]
    return page(request, "admin/studies.html", {"studies": rows})


@router.get("/admin/studies/new", include_in_schema=False)
def new_study_page(request: Request) -> Response:
    return _new_study_form(request, {})


def _new_study_form(
    request: Request, values: dict[str, Any], error: str | None = None, status_code: int = status.HTTP_200_OK
) -> Response:
    presets = _preset_choices()
    context = {
        "presets": presets,
        "chosen": values.get("preset") if values else _preselected(presets),
        "values": values,
        "error": error,
        "max_participants": MAX_PARTICIPANTS,
    }
    return page(request, "admin/new_study.html", context, status_code)


def _preselected(presets: list[dict[str, Any]]) -> str | None:
    """The preset a new study's form starts with: the paper's main user study, if this
    installation can run it; else none (never merely the first by name: an ablation)."""
    runs = {choice["name"] for choice in presets if choice["problem"] is None}
    return MAIN_PRESET if MAIN_PRESET in runs else None


@router.post("/admin/studies", include_in_schema=False)
def create_study_form(
    request: Request,
    session: DatabaseDep,
    experimenter: CurrentExperimenter,
    preset: Annotated[str, Form()] = "",
    name: Annotated[str, Form()] = "",
    participants: Annotated[str, Form()] = "",
) -> Response:
    """Create a study from a preset, with its participants (blank: one per order of
    the preset's Latin square)."""
    values = {"preset": preset, "name": name, "participants": participants}
    try:
        study, enrolled = _create(session, experimenter, preset, name, participants)
    except (StudyError, ValueError) as error:
        return _new_study_form(request, values, str(error), status.HTTP_422_UNPROCESSABLE_CONTENT)
    message = (
        f"Study {study.id} created from {study.preset} {study.preset_version}, {len(enrolled)} participants."
    )
    return redirect(request, study_url(study.id), message)


def _create(
    session: Session, experimenter: Any, preset_name: str, name: str, participants: str
) -> tuple[Study, list[Participant]]:
    if preset_name not in PRESET_NAMES:
        raise ValueError(f"preset: choose one of {', '.join(PRESET_NAMES)}")
    usable = runnable(load_preset(preset_name))
    count = (
        len(williams_square(len(usable.systems))) if not participants.strip() else whole_number(participants)
    )
    trimmed = name.strip()
    if len(trimmed) > 200:
        raise ValueError("name: at most 200 characters (or blank for the preset's title and the date)")
    return create_study(
        session, usable, count, known_systems=SYSTEM_NAMES, name=trimmed or None, actor=experimenter
    )


# ---- JSON ----


@router.get("/api/admin/studies")
def studies_api(session: DatabaseDep) -> list[dict[str, Any]]:
    """Every study, newest first: id, name, preset, the consent page's contact (null:
    its links do not open yet), settings, participants by status."""
    counts = _counts(session)
    studies = session.exec(select(Study).order_by(col(Study.id).desc())).all()
    return [_study_public(study, counts.get(study.id or 0, {})) for study in studies]
