"""Logins limited per account name and per client address in a moving window (the
``limits`` library, in memory). Each attempt is counted before its password is checked,
so that attempts sent at once cannot pass a limit together (nor run more argon2
verifications at once than the limits allow); a successful login takes its account's
count back to zero. Past either limit, logins are refused (429) until the oldest
attempt leaves the window. A name that has no account counts like one that has, so the
answer does not tell which exist."""

from __future__ import annotations

import time

from limits import RateLimitItemPerSecond
from limits.storage import MemoryStorage
from limits.strategies import MovingWindowRateLimiter

KEY_CHARACTERS = 128
"""The account key is the name as typed, cut to this length [characters]."""


class LoginLimiter:
    def __init__(self, *, per_account: int, per_address: int, window_s: int) -> None:
        self._limiter = MovingWindowRateLimiter(MemoryStorage())
        self._per_account = RateLimitItemPerSecond(per_account, window_s)
        self._per_address = RateLimitItemPerSecond(per_address, window_s)

    def attempt(self, name: str, address: str) -> float | None:
        """Count a login of ``name`` from ``address``: None when it may be checked, else
        how long until one may [s] (and then it is not counted)."""
        for item, key in (
            (self._per_address, ("address", address)),
            (self._per_account, self._account(name)),
        ):
            if not self._limiter.hit(item, *key):
                reset_s = self._limiter.get_window_stats(item, *key).reset_time
                return max(0.0, reset_s - time.time())
        return None

    def succeeded(self, name: str) -> None:
        """The account's count starts again (the address keeps its count)."""
        self._limiter.clear(self._per_account, *self._account(name))

    @staticmethod
    def _account(name: str) -> tuple[str, str]:
        return "account", name[:KEY_CHARACTERS]
