"""Which security headers each kind of answer gets: the one place that says it
(server/webapp/security/headers.py sends them, on every HTTP answer).

Every answer gets ``X-Content-Type-Options: nosniff`` (a browser takes its type as
sent), ``X-Frame-Options: SAMEORIGIN`` and a Content-Security-Policy with
``frame-ancestors 'self'`` (no other site frames a page of this one: clickjacking; the
spectate, replay and live pages frame views of this site), and
``Referrer-Policy: no-referrer``: a participant's link is their secret, and it is in
the address of every page of theirs, so no request a page makes carries the page's
address. The admin pages keep ``same-origin`` (the address goes to this site only):
a form sent after its login ended comes back to its page after the login through it
(server/webapp/error_pages.py), and no admin page's address is a secret.

The participant's and the admin side's answers are not stored by the browser or a
proxy (``Cache-Control: no-store``): they carry the participant's link, answers and
data.

The policies, by kind (see :func:`kind_of`):

- this app's own pages (participant, admin, sandbox and live): scripts and styles from
  this site only (no inline script exists in the templates; inline styles do, and a
  style cannot run code), connections to this site, frames of this site (the 3D view);
- viser's client page (the 3D view): only its own two inline scripts, by their hashes
  (server/webapp/security/viser_client.py), WebAssembly (its zstd decoder), code made
  from strings (``'unsafe-eval'``: without it viser's splat sorter fails to bind as the
  client starts, and the live page's view then misbehaves: tests/browser), workers
  from ``blob:``, its inline styles, connections to this site only (``'self'`` covers
  ws: and wss: of this host) and to ``data:`` (it fetches its packed decoder and an
  environment map from data: addresses);
- FastAPI's API description (``/docs``, ``/redoc``; development only, see
  server/webapp/app.py): the scripts and styles it loads from its CDN;
- everything else (JSON, static files, downloads, images): nothing at all, framed by
  this site only.
"""

from __future__ import annotations

import re
from enum import StrEnum

from server.webapp.security.viser_client import CLIENT_HTML, client_scripts


class Kind(StrEnum):
    PARTICIPANT = "participant page"
    ADMIN = "admin page"
    SANDBOX = "sandbox or live page"
    VISER = "viser's client"
    API_DOCS = "API description"
    DATA = "JSON, a file or an image"


VISER_PAGES = re.compile(
    r"/viewer/[^/]+/(?:inset/)?|/admin/spectate/[^/]+/viewer/|/admin/playbacks/[^/]+/viewer/"
)
"""The paths viser's client is served at (server/webapp/routes/viewer.py, admin/live.py,
admin/replay.py)."""
API_DOCS_PAGES = frozenset({"/docs", "/docs/oauth2-redirect", "/redoc"})
PARTICIPANT_PREFIXES = ("/p/", "/api/p/")
ADMIN_PREFIXES = ("/admin", "/api/admin")
FASTAPI_CDN = "https://cdn.jsdelivr.net"
"""Where FastAPI's /docs and /redoc pages load their scripts and styles from."""


def _policy(directives: dict[str, str]) -> str:
    return "; ".join(f"{name} {sources}" for name, sources in directives.items())


def _viser_policy() -> str:
    scripts = client_scripts(CLIENT_HTML)
    return _policy(
        {
            "default-src": "'none'",
            "script-src": f"'sha256-{scripts.loader_sha256}' 'sha256-{scripts.application_sha256}' "
            "'wasm-unsafe-eval' 'unsafe-eval'",
            "worker-src": "blob:",
            "style-src": "'self' 'unsafe-inline'",
            "img-src": "'self' data: blob:",
            "font-src": "'self' data:",
            "connect-src": "'self' data: blob:",
            "frame-ancestors": "'self'",
            "base-uri": "'none'",
            "form-action": "'none'",
        }
    )


OWN_PAGES = _policy(
    {
        "default-src": "'none'",
        "script-src": "'self'",
        "style-src": "'self' 'unsafe-inline'",
        "img-src": "'self'",
        "connect-src": "'self'",
        "frame-src": "'self'",
        "form-action": "'self'",
        "frame-ancestors": "'self'",
        "base-uri": "'none'",
    }
)
API_DOCS = _policy(
    {
        "default-src": "'none'",
        "script-src": f"'unsafe-inline' {FASTAPI_CDN}",  # the page's own start-up script
        "style-src": f"'unsafe-inline' {FASTAPI_CDN} https://fonts.googleapis.com",
        "font-src": "https://fonts.gstatic.com",
        "img-src": "'self' data: https://fastapi.tiangolo.com https://cdn.redoc.ly",
        "worker-src": "blob:",
        "connect-src": "'self'",
        "frame-ancestors": "'self'",
        "base-uri": "'none'",
    }
)
NOTHING = _policy({"default-src": "'none'", "frame-ancestors": "'self'"})

POLICIES: dict[Kind, str] = {
    Kind.PARTICIPANT: OWN_PAGES,
    Kind.ADMIN: OWN_PAGES,
    Kind.SANDBOX: OWN_PAGES,
    Kind.VISER: _viser_policy(),
    Kind.API_DOCS: API_DOCS,
    Kind.DATA: NOTHING,
}
EVERY_ANSWER = {"X-Content-Type-Options": "nosniff", "X-Frame-Options": "SAMEORIGIN"}
NO_REFERRER = "no-referrer"
ADMIN_REFERRER = "same-origin"
NO_STORE = "no-store"


def kind_of(path: str, content_type: str) -> Kind:
    """The kind of the answer to ``path`` whose Content-Type is ``content_type``."""
    if not content_type.startswith("text/html"):
        return Kind.DATA
    if VISER_PAGES.fullmatch(path):
        return Kind.VISER
    if path in API_DOCS_PAGES:
        return Kind.API_DOCS
    if path.startswith(PARTICIPANT_PREFIXES):
        return Kind.PARTICIPANT
    if path.startswith(ADMIN_PREFIXES):
        return Kind.ADMIN
    return Kind.SANDBOX


def headers_for(path: str, content_type: str) -> dict[str, str]:
    """Every security header the answer to ``path`` gets."""
    kind = kind_of(path, content_type)
    headers = {
        **EVERY_ANSWER,
        "Content-Security-Policy": POLICIES[kind],
        "Referrer-Policy": ADMIN_REFERRER if kind is Kind.ADMIN else NO_REFERRER,
    }
    if path.startswith(PARTICIPANT_PREFIXES + ADMIN_PREFIXES):
        headers["Cache-Control"] = NO_STORE
    return headers
