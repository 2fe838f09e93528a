"""What the experimenters' pages share: rendering a page with the flash message of the
POST that led to it (POST-redirect-GET), the redirect that carries it, looking up a
study or a participant from the address (404 in words), a participant's link and
its QR code, a whole number typed on a form.

The flash is a short-lived cookie (path /admin, HttpOnly, SameSite=Lax), read and
cleared by the next page: the message never travels in the address.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any
from urllib.parse import quote, unquote

import segno
from fastapi import HTTPException, Request, status
from fastapi.responses import RedirectResponse, Response
from markupsafe import Markup
from sqlmodel import Session

from server.webapp.security import admin_templates
from server.webapp.security.cookies import is_https
from study.errors import StudyError
from study.participants.enrolment import MAX_PARTICIPANTS, participant_by_code, study_by_id
from study.storage.tables import Participant, Study

FLASH_COOKIE = "pointandgo_flash"
FLASH_MAX_AGE_S = 60
"""A flash not shown within this long is dropped (it belongs to the page just after a POST)."""
FLASH_MAX_CHARACTERS = 500


def page(
    request: Request, template: str, context: Mapping[str, Any], status_code: int = status.HTTP_200_OK
) -> Response:
    """The admin page ``template`` with ``context``, the pending flash message shown
    (and cleared) and no caching (pages show live state and secret links)."""
    flash = request.cookies.get(FLASH_COOKIE)
    shown = {"flash": unquote(flash)[:FLASH_MAX_CHARACTERS] if flash else None, **context}
    response = admin_templates.TemplateResponse(request, template, shown, status_code=status_code)
    if flash:
        response.delete_cookie(FLASH_COOKIE, path="/admin")
    response.headers["Cache-Control"] = "no-store"
    return response


def redirect(request: Request, url: str, message: str) -> RedirectResponse:
    """303 to ``url`` (a GET), which shows ``message``."""
    response = RedirectResponse(url, status.HTTP_303_SEE_OTHER)
    response.set_cookie(
        FLASH_COOKIE,
        quote(message[:FLASH_MAX_CHARACTERS]),
        max_age=FLASH_MAX_AGE_S,
        path="/admin",
        httponly=True,
        samesite="lax",
        secure=is_https(request),
    )
    return response


@contextmanager
def not_found() -> Iterator[None]:
    """A study or participant that does not exist: 404, the message naming what does."""
    try:
        yield
    except StudyError as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from None


@contextmanager
def unprocessable() -> Iterator[None]:
    """A change asked through the JSON API that cannot be made: 422 with the reason,
    nothing changed."""
    try:
        yield
    except StudyError as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(error)) from None


def find_study(session: Session, study_id: int) -> Study:
    with not_found():
        return study_by_id(session, study_id)


def find_participant(session: Session, study_id: int, code: str) -> tuple[Study, Participant]:
    with not_found():
        study = study_by_id(session, study_id)
        return study, participant_by_code(session, study, code)


def participant_link(request: Request, participant: Participant) -> str:
    """The participant's link on this server, as the experimenter's browser reaches it."""
    return f"{str(request.base_url).rstrip('/')}/p/{participant.token}"


def qr_svg(url: str, label: str) -> Markup:
    """``url`` as a QR code (medium error correction), inline SVG titled ``label``."""
    code = segno.make(url, error="m")
    return Markup(code.svg_inline(scale=4, omitsize=True, title=label, svgclass="qr-code"))


def study_url(study_id: int | None) -> str:
    return f"/admin/studies/{study_id}"


def participant_url(study_id: int, code: str) -> str:
    return f"/admin/studies/{study_id}/participants/{quote(code)}"


def whole_number(text: str, what: str = "participants") -> int:
    """``text`` as a whole number of participants; the error says what is taken."""
    try:
        return int(text.strip())
    except ValueError:
        raise ValueError(f"{what}: a whole number from 0 to {MAX_PARTICIPANTS}") from None
