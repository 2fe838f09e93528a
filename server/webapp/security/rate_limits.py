"""Failed logins counted per account name and per client address in a moving window
(the ``limits`` library, in memory): past either limit, logins are refused (429) until
the oldest failure leaves the window. A name that has no account counts like one that
has, so the answer does not tell which exist."""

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

    def _keys(self, name: str, address: str) -> tuple[tuple[RateLimitItemPerSecond, str, str], ...]:
        return (self._per_account, "account", name[:KEY_CHARACTERS]), (self._per_address, "address", address)

    def retry_after_s(self, name: str, address: str) -> float | None:
        """None while a login of ``name`` from ``address`` may be tried; else how long
        until it may [s]."""
        waits = [
            self._limiter.get_window_stats(item, kind, key).reset_time - time.time()
            for item, kind, key in self._keys(name, address)
            if not self._limiter.test(item, kind, key)
        ]
        return max(0.0, *waits) if waits else None

    def failed(self, name: str, address: str) -> None:
        for item, kind, key in self._keys(name, address):
            self._limiter.hit(item, kind, key)

    def succeeded(self, name: str) -> None:
        """The account's own count starts again (the address keeps its count)."""
        item, kind, key = self._keys(name, "")[0]
        self._limiter.clear(item, kind, key)
