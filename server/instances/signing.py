"""The secret key an instance signs with, and what it signs: the login forms' tokens
(server/webapp/security) and its trials' session tokens.

A study trial's session token is ``<owner>.<HMAC of the trial's id>``: the instance that
runs the trial makes it, and any other that shares the key can hand it to the
participant whose request reached it (it never needs to be stored). Instances that
share a database must share the key; each writes a check of it (an HMAC of a fixed text)
in its registration, and one whose check differs from a running instance's refuses to start.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import logging
import secrets

from server.instances.names import routed
from server.settings import Settings

log = logging.getLogger(__name__)

RANDOM_KEY_BYTES = 32
TOKEN_DIGEST_BYTES = 16
"""A trial session token's secret part: 128 bits of HMAC-SHA-256, as secrets.token_urlsafe(16)."""
KEY_CHECK_TEXT = b"pointandgo: the key instances share"


def signing_key(settings: Settings) -> bytes:
    """The configured secret key; in development without one (or with a blank one: .env's
    empty line), a random key of this process (Settings refuses that in production)."""
    given = "" if settings.secret_key is None else settings.secret_key.get_secret_value()
    if given.strip():
        return given.encode()
    log.warning(
        "no POINTANDGO_SECRET_KEY: login forms and trial sessions are signed with a random key of this"
        " server process (a login form opened before a restart must be reloaded, and no other instance"
        " can share its database); production needs one set"
    )
    return secrets.token_bytes(RANDOM_KEY_BYTES)


def key_check(key: bytes) -> str:
    """What an instance's registration says of its key (it does not give the key away)."""
    return hmac.new(key, KEY_CHECK_TEXT, hashlib.sha256).hexdigest()[:32]


def trial_session_token(owner: str, key: bytes, trial_id: int) -> str:
    """The token of the live session that runs trial ``trial_id`` on instance ``owner``."""
    digest = hmac.new(key, f"trial session {trial_id}".encode(), hashlib.sha256).digest()
    secret = base64.urlsafe_b64encode(digest[:TOKEN_DIGEST_BYTES]).rstrip(b"=").decode()
    return routed(owner, secret)
