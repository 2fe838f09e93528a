"""Logins limited per account name, per client address and over the whole server, in
moving windows (the ``limits`` library, in memory).

- Per account and per address (an IPv6 address by its /64: server/client_address.py), each
  attempt is counted before its password is checked, so that attempts sent at once
  cannot pass a limit together; a successful login takes its account's count back to
  zero.
- Over the server, failed logins are counted from every address together. Past that
  limit, an address that has itself failed within the window is refused, while an
  address with no failure is still checked: an attack from many addresses gets one
  check from each, and cannot lock out an experimenter who types the right password
  from somewhere else. Failures are counted after their check (a success is not one),
  so the checks in flight when it fills (at most those the password-check line holds,
  password_checks.py) can pass it together.

Past a limit, logins are refused (429) until the oldest attempt leaves the window. A name
that has no account counts like one that has, so the answer does not tell which exist."""

from __future__ import annotations

import time
from dataclasses import dataclass

from limits import RateLimitItemPerSecond
from limits.storage import MemoryStorage
from limits.strategies import MovingWindowRateLimiter

from server.client_address import address_key

KEY_CHARACTERS = 128
"""The account key is the name as typed, cut to this length [characters]."""
SERVER_KEY = "all addresses"


@dataclass(frozen=True)
class Refusal:
    """A login refused before its check: why (a phrase for the page), and how long until
    one may be tried [s]."""

    because: str
    wait_s: float


class LoginLimiter:
    def __init__(self, *, per_account: int, per_address: int, per_server: int, window_s: int) -> None:
        self._limiter = MovingWindowRateLimiter(MemoryStorage())
        self._per_account = RateLimitItemPerSecond(per_account, window_s)
        self._per_address = RateLimitItemPerSecond(per_address, window_s)
        self._per_server = RateLimitItemPerSecond(per_server, window_s)
        self._address_failed = RateLimitItemPerSecond(1, window_s)
        """Full once the address has failed within the window."""

    def attempt(self, name: str, address: str) -> Refusal | None:
        """Count a login of ``name`` from ``address``: None when it may be checked, else
        why not and for how long (and then it is not counted where it was refused)."""
        group = ("address", address_key(address))
        failed_here = not self._limiter.test(self._address_failed, "failed", *group[1:])
        if failed_here and not self._limiter.test(self._per_server, SERVER_KEY):
            because = "after too many failed logins on this server lately"
            return self._refusal(because, self._per_server, SERVER_KEY)
        for item, key, because in (
            (self._per_address, group, "from this address"),
            (self._per_account, self._account(name), "with this name"),
        ):
            if not self._limiter.hit(item, *key):
                return self._refusal(f"after too many logins {because}", item, *key)
        return None

    def failed(self, address: str) -> None:
        """A checked login was wrong: it counts against the server's limit, and its address
        is one that has failed."""
        self._limiter.hit(self._address_failed, "failed", address_key(address))
        self._limiter.hit(self._per_server, SERVER_KEY)

    def succeeded(self, name: str) -> None:
        """The account's count starts again (the address keeps its count)."""
        self._limiter.clear(self._per_account, *self._account(name))

    def _refusal(self, because: str, item: RateLimitItemPerSecond, *key: str) -> Refusal:
        reset_s = self._limiter.get_window_stats(item, *key).reset_time
        return Refusal(because, max(0.0, reset_s - time.time()))

    @staticmethod
    def _account(name: str) -> tuple[str, str]:
        return "account", name[:KEY_CHARACTERS]
