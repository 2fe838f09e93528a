"""The admin pages' templates: every page's context has ``experimenter`` (the name, or
None when nobody is logged in) and ``csrf_token`` (the login's, or the login form's), and
every page is sent with headers that keep other sites from framing it (clickjacking) and
browsers from guessing its type."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fastapi.templating import Jinja2Templates
from starlette.background import BackgroundTask
from starlette.requests import Request
from starlette.templating import _TemplateResponse

from study.accounts.login_sessions import Login
from web import TEMPLATES_DIR

ADMIN_PAGE_HEADERS = {
    "X-Frame-Options": "SAMEORIGIN",  # the spectate and replay pages frame views of this site
    "Content-Security-Policy": "frame-ancestors 'self'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "same-origin",
}


def _admin_context(request: Request) -> dict[str, Any]:
    login: Login | None = getattr(request.state, "admin_login", None)
    if login is not None:
        return {"experimenter": login.experimenter.name, "csrf_token": login.session.csrf_token}
    return {"experimenter": None, "csrf_token": getattr(request.state, "login_form_token", None)}


class AdminTemplates(Jinja2Templates):
    def TemplateResponse(  # noqa: N802 (Starlette's name)
        self,
        request: Request,
        name: str,
        context: dict[str, Any] | None = None,
        status_code: int = 200,
        headers: Mapping[str, str] | None = None,
        media_type: str | None = None,
        background: BackgroundTask | None = None,
    ) -> _TemplateResponse:
        sent = {**ADMIN_PAGE_HEADERS, **(headers or {})}
        return super().TemplateResponse(request, name, context, status_code, sent, media_type, background)


admin_templates = AdminTemplates(directory=TEMPLATES_DIR, context_processors=[_admin_context])
