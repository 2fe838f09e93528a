"""The admin pages' templates: every page's context has ``experimenter`` (the name, or
None when nobody is logged in) and ``csrf_token`` (the login's, or the login form's).
Their security headers, as every answer's, are server/webapp/security/policies.py's."""

from __future__ import annotations

from typing import Any

from fastapi.templating import Jinja2Templates
from starlette.requests import Request

from study.accounts.login_sessions import Login
from web import TEMPLATES_DIR


def _admin_context(request: Request) -> dict[str, Any]:
    login: Login | None = getattr(request.state, "admin_login", None)
    if login is not None:
        return {"experimenter": login.experimenter.name, "csrf_token": login.session.csrf_token}
    return {"experimenter": None, "csrf_token": getattr(request.state, "login_form_token", None)}


admin_templates = Jinja2Templates(directory=TEMPLATES_DIR, context_processors=[_admin_context])
