"""The admin side's security: logins by cookie, CSRF tokens, the guard every admin route
is made with, and the templates every admin page renders through (docs/security.md)."""

from server.webapp.security.guard import (
    CSRF_FIELD,
    CSRF_HEADER,
    CurrentExperimenter,
    LoginRequiredError,
    admin_router,
    require_login,
)
from server.webapp.security.templates import admin_templates
from server.webapp.security.websockets import experimenter_of_websocket

__all__ = [
    "CSRF_FIELD",
    "CSRF_HEADER",
    "CurrentExperimenter",
    "LoginRequiredError",
    "admin_router",
    "admin_templates",
    "experimenter_of_websocket",
    "require_login",
]
