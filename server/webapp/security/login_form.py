"""The login form's protection against login CSRF (another site logging the browser
in to an account of its choosing): before any session exists, the form's token is an
HMAC, under the app's secret key, of a random secret in a SameSite=Strict cookie and
of the time it was issued. Another site can neither read the token nor set the cookie."""

from __future__ import annotations

import hashlib
import hmac
import secrets
import time

LOGIN_FORM_MAX_AGE_S = 3600
"""A login form stays usable this long after it was served [s]."""
NONCE_BYTES = 16


def new_nonce() -> str:
    return secrets.token_urlsafe(NONCE_BYTES)


def form_token(key: bytes, nonce: str, issued_s: int | None = None) -> str:
    issued_s = int(time.time()) if issued_s is None else issued_s
    return f"{issued_s}.{_mac(key, nonce, issued_s)}"


def token_valid(key: bytes, nonce: str | None, token: str | None) -> bool:
    """Whether ``token`` was made for this cookie's ``nonce`` within the last hour."""
    if not nonce or not token:
        return False
    issued, _, mac = token.partition(".")
    if not issued.isdigit():
        return False
    age_s = time.time() - int(issued)
    fresh = -60 <= age_s <= LOGIN_FORM_MAX_AGE_S  # a minute of clock slack
    return hmac.compare_digest(mac, _mac(key, nonce, int(issued))) and fresh


def _mac(key: bytes, nonce: str, issued_s: int) -> str:
    return hmac.new(key, f"login-form:{nonce}:{issued_s}".encode(), hashlib.sha256).hexdigest()
