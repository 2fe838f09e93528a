"""Changing a study's settings (until the first participant has started), from its
page's form and as JSON. Every change is audited (study.participants.study_settings)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Body, Request
from fastapi.responses import Response

from server.webapp.deps import DatabaseDep, TrialsDep
from server.webapp.routes.admin.forms import find_study, redirect, study_url, unprocessable
from server.webapp.routes.admin.ids import RowId
from server.webapp.routes.admin.study_page import BOOL_SETTINGS, FLOAT_SETTINGS, SETTING_LABELS, study_error
from server.webapp.security import CurrentExperimenter, admin_router
from study.errors import StudyError
from study.participants.study_settings import SettingsError, edit_settings

router = admin_router(tags=["admin: studies"])


@router.post("/admin/studies/{study_id}/settings", include_in_schema=False)
async def settings_form(
    request: Request,
    study_id: RowId,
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
        return study_error(
            request, session, trials, study, "settings", message, values=values, invalid=list(error.problems)
        )
    except StudyError as error:
        values = {**study.settings, **submitted, **ticked}
        return study_error(request, session, trials, study, "settings", str(error), values=values)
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


@router.post("/api/admin/studies/{study_id}/settings")
def settings_api(
    study_id: RowId,
    body: Annotated[dict[str, Any], Body()],
    session: DatabaseDep,
    experimenter: CurrentExperimenter,
) -> dict[str, Any]:
    """Change some settings (keys of the study's settings, typed as JSON); the settings now."""
    study = find_study(session, study_id)
    with unprocessable():
        edit_settings(session, study, body, actor=experimenter)
    return dict(study.settings)
