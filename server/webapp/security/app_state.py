"""The admin side's per-app state, made at its first use: the key that signs login
forms (the instance's, server/instances/signing.py), the failed-login limiter and the
line of password checks (both in memory: each instance counts its own, docs/security.md)."""

from __future__ import annotations

import threading
from dataclasses import dataclass

from starlette.applications import Starlette

from server.settings import Settings
from server.webapp.security.password_checks import PasswordCheckLine
from server.webapp.security.rate_limits import LoginLimiter


@dataclass(frozen=True)
class AdminSecurity:
    signing_key: bytes
    limiter: LoginLimiter
    checks: PasswordCheckLine


_making = threading.Lock()


def security_of(app: Starlette) -> AdminSecurity:
    """The app's admin security state, made once (thread-safe)."""
    with _making:
        made: AdminSecurity | None = getattr(app.state, "admin_security", None)
        if made is None:
            made = _make(app.state.settings, app.state.signing_key)
            app.state.admin_security = made
    return made


def _make(settings: Settings, key: bytes) -> AdminSecurity:
    limiter = LoginLimiter(
        per_account=settings.login_failures_per_account,
        per_address=settings.login_failures_per_address,
        per_server=settings.login_failures_per_server,
        window_s=settings.login_failure_window_s,
    )
    checks = PasswordCheckLine(
        at_once=settings.login_checks_at_once,
        waiting=settings.login_checks_waiting,
        wait_s=settings.login_check_wait_s,
    )
    return AdminSecurity(signing_key=key, limiter=limiter, checks=checks)
