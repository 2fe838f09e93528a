"""The experimenter's studies: the list, a new study from a preset, a study's page
(its settings while they can change, its participants and their progress, adding
participants, closing it), and the same as JSON under /api/admin.

Every form posts, then redirects to a page that says what was done
(POST-redirect-GET); a change that cannot be made is said next to its form, with
nothing changed (422). Every change is audited (study.participants: one
transaction for the change and its audit entry).
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Body, Form, Request, status
from fastapi.responses import Response
from pydantic import BaseModel, Field
from sqlmodel import Session, col, func, select

from controllers import SYSTEM_NAMES
from server.protocols import runnable
from server.trials.runner import TrialRunner
from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.forms import (
    find_study,
    page,
    participant_link,
    redirect,
    study_url,
    unprocessable,
)
from server.webapp.security import CurrentExperimenter, admin_router
from study.errors import StudyError
from study.participants.actions import iso
from study.participants.closing import close_study
from study.participants.enrolment import MAX_PARTICIPANTS, create_study, enrol_many
from study.participants.overview import Progress, progress_of
from study.participants.study_settings import TASK_ORDERS, SettingsError, edit_settings, settings_editable
from study.protocol.counterbalance import williams_square
from study.protocol.flow import system_labels
from study.protocol.presets import PRESET_NAMES, Preset, StudySettings, load_preset
from study.storage.tables import Participant, Study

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
        "settings": study.settings,
        "participants": counts,
    }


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
        "live": trials.live(participant.token) is not None,
        "last_seen_at": iso(participant.last_seen_at),
        "data_deleted": participant.data_deleted_at is not None,
        "link": participant_link(request, participant),
    }


def _study_context(
    request: Request, session: Session, trials: TrialRunner, study: Study, **extra: Any
) -> dict[str, Any]:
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
        "errors": {},
        "invalid": [],
        **extra,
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
    context = {
        "presets": _preset_choices(),
        "values": values,
        "error": error,
        "max_participants": MAX_PARTICIPANTS,
    }
    return page(request, "admin/new_study.html", context, status_code)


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
    count = len(williams_square(len(usable.systems))) if not participants.strip() else _whole(participants)
    trimmed = name.strip()
    if len(trimmed) > 200:
        raise ValueError("name: at most 200 characters (or blank for the preset's title and the date)")
    return create_study(
        session, usable, count, known_systems=SYSTEM_NAMES, name=trimmed or None, actor=experimenter
    )


def _whole(text: str, what: str = "participants") -> int:
    try:
        return int(text.strip())
    except ValueError:
        raise ValueError(f"{what}: a whole number from 0 to {MAX_PARTICIPANTS}") from None


@router.get("/admin/studies/{study_id}", include_in_schema=False)
def study_page(request: Request, study_id: int, session: DatabaseDep, trials: TrialsDep) -> Response:
    """A study: its settings, its participants and their progress, its links."""
    study = find_study(session, study_id)
    return page(request, "admin/study.html", _study_context(request, session, trials, study))


def _study_error(
    request: Request, session: Session, trials: TrialRunner, study: Study, form: str, error: str, **extra: Any
) -> Response:
    session.refresh(study)
    context = _study_context(request, session, trials, study, errors={form: error}, **extra)
    return page(request, "admin/study.html", context, status.HTTP_422_UNPROCESSABLE_CONTENT)


@router.post("/admin/studies/{study_id}/settings", include_in_schema=False)
async def settings_form(
    request: Request,
    study_id: int,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
) -> Response:
    """Change the study's settings (until the first participant has started)."""
    study = find_study(session, study_id)
    form = await request.form()
    submitted = {key: str(form.get(key, "")) for key in (*FLOAT_SETTINGS, "task_order")}
    ticked = {key: key in form for key in BOOL_SETTINGS}
    try:
        changes = {**_numbers(submitted), **ticked, "task_order": submitted["task_order"]}
        edit_settings(session, study, changes, actor=experimenter)
    except SettingsError as error:
        message = " ".join(f"{_label(key)}: {problem}." for key, problem in error.problems.items())
        values = {**study.settings, **submitted, **ticked}
        return _study_error(
            request, session, trials, study, "settings", message, values=values, invalid=list(error.problems)
        )
    except StudyError as error:
        values = {**study.settings, **submitted, **ticked}
        return _study_error(request, session, trials, study, "settings", str(error), values=values)
    return redirect(request, study_url(study_id), "Settings saved.")


def _numbers(submitted: dict[str, str]) -> dict[str, float]:
    """The form's numbers; every one that is not a number is refused together."""
    numbers: dict[str, float] = {}
    problems: dict[str, str] = {}
    for key in FLOAT_SETTINGS:
        try:
            numbers[key] = float(submitted[key])
        except ValueError:
            problems[key] = f"a number, got {submitted[key].strip()[:40]!r}"
    if problems:
        raise SettingsError(problems)
    return numbers


def _label(key: str) -> str:
    return SETTING_LABELS[key][0] if key in SETTING_LABELS else key


@router.post("/admin/studies/{study_id}/close", include_in_schema=False)
def close_form(
    request: Request,
    study_id: int,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    confirm: Annotated[str, Form()] = "",
) -> Response:
    """Close the study (asked to confirm): it enrols nobody any more, and its links say it is closed."""
    study = find_study(session, study_id)
    if confirm != "yes":
        return _study_error(
            request, session, trials, study, "close", "Tick the box to confirm closing the study."
        )
    try:
        _close(session, trials, study, experimenter)
    except StudyError as error:
        return _study_error(request, session, trials, study, "close", str(error))
    return redirect(request, study_url(study_id), f"Study {study_id} is closed.")


def _close(session: Session, trials: TrialRunner, study: Study, experimenter: Any) -> Study:
    """Close the study; a trial running then is stored as abandoned (the study was
    closed, audited with the close), then its live session is stopped."""
    running = [row.participant.token for row in progress_of(session, study) if row.running is not None]
    closed = close_study(session, study, actor=experimenter)
    for token in running:
        trials.abandon(token)  # its end is stored already: the first end wins
    return closed


@router.post("/admin/studies/{study_id}/participants", include_in_schema=False)
def add_participants_form(
    request: Request,
    study_id: int,
    session: DatabaseDep,
    trials: TrialsDep,
    experimenter: CurrentExperimenter,
    count: Annotated[str, Form()] = "1",
) -> Response:
    """Enrol more participants (freed slots first)."""
    study = find_study(session, study_id)
    try:
        enrolled = enrol_many(session, study, _whole(count), actor=experimenter)
    except (StudyError, ValueError) as error:
        return _study_error(request, session, trials, study, "add", str(error), add_count=count)
    codes = ", ".join(participant.code for participant in enrolled)
    return redirect(request, study_url(study_id), f"Added {len(enrolled)}: {codes}.")


# ---- JSON ----


class AddParticipants(BaseModel):
    count: int = Field(ge=1, le=MAX_PARTICIPANTS, strict=True)


@router.get("/api/admin/studies")
def studies_api(session: DatabaseDep) -> list[dict[str, Any]]:
    """Every study, newest first: id, name, preset, settings, participants by status."""
    counts = _counts(session)
    studies = session.exec(select(Study).order_by(col(Study.id).desc())).all()
    return [_study_public(study, counts.get(study.id or 0, {})) for study in studies]


@router.get("/api/admin/studies/{study_id}/participants")
def participants_api(
    request: Request, study_id: int, session: DatabaseDep, trials: TrialsDep
) -> list[dict[str, Any]]:
    """Every participant's progress: status, step (number of total; block, system,
    task, trial), steps queued again, the running trial, live or not, last seen, link."""
    study = find_study(session, study_id)
    return [progress_public(request, trials, row) for row in progress_of(session, study)]


@router.post("/api/admin/studies/{study_id}/participants", status_code=status.HTTP_201_CREATED)
def add_participants_api(
    request: Request,
    study_id: int,
    body: Annotated[AddParticipants, Body()],
    session: DatabaseDep,
    experimenter: CurrentExperimenter,
) -> list[dict[str, str]]:
    """Enrol ``count`` participants; their codes and links."""
    study = find_study(session, study_id)
    with unprocessable():
        enrolled = enrol_many(session, study, body.count, actor=experimenter)
    return [{"code": p.code, "link": participant_link(request, p)} for p in enrolled]


@router.post("/api/admin/studies/{study_id}/settings")
def settings_api(
    study_id: int,
    body: Annotated[dict[str, Any], Body()],
    session: DatabaseDep,
    experimenter: CurrentExperimenter,
) -> dict[str, Any]:
    """Change some settings (keys of the study's settings, typed as JSON); the settings now."""
    study = find_study(session, study_id)
    with unprocessable():
        edit_settings(session, study, body, actor=experimenter)
    return dict(study.settings)


@router.post("/api/admin/studies/{study_id}/close")
def close_api(
    study_id: int, session: DatabaseDep, trials: TrialsDep, experimenter: CurrentExperimenter
) -> dict[str, Any]:
    """Close the study; when it closed."""
    study = find_study(session, study_id)
    with unprocessable():
        _close(session, trials, study, experimenter)
    return {"id": study.id, "closed_at": iso(study.closed_at)}
