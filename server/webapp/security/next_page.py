"""Where a login leads: only to a page of the admin side of this server (no open
redirect to another site)."""

from __future__ import annotations

from urllib.parse import urlsplit

from server.webapp.security.cookies import LOGIN_PATH

ADMIN_HOME = "/admin/"


def local_admin_page(value: str | None) -> str:
    """``value`` if it is a path under /admin on this server (not the login page), else
    the admin home. A scheme, a host, ``//``, a backslash or a control character (which
    browsers drop or turn into ``/``) is refused, and so is a dot segment (``..``, also as
    ``%2e``), which browsers resolve out of /admin."""
    if not value or any(ord(c) < 0x20 or c in "\\\x7f" for c in value) or value.startswith("//"):
        return ADMIN_HOME
    parts = urlsplit(value)
    if parts.scheme or parts.netloc:
        return ADMIN_HOME
    if parts.path != "/admin" and not parts.path.startswith("/admin/"):
        return ADMIN_HOME
    if parts.path.startswith(LOGIN_PATH):
        return ADMIN_HOME
    segments = parts.path.lower().replace("%2e", ".").split("/")
    if "." in segments or ".." in segments:
        return ADMIN_HOME
    return value
