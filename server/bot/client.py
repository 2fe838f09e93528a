"""The participant's JSON API (server/webapp/routes/participant_api.py), as a simulated
participant calls it over HTTP: where they are, a step's answers, a trial's start.

Every answer the server gives that a participant's page would not expect is a
:class:`RefusedError`, which names the request and the server's message: the bot
stops on it, and says why. A 503 (the server full, its database not answering for a
moment) says to try again: the participant does, a few seconds later, as a person
reading it would, for up to half a minute (``notices`` counts them).
"""

from __future__ import annotations

import asyncio
import json
import time
import urllib.error
import urllib.request
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import quote, urlsplit

TIMEOUT_S = 30.0
AGAIN_AFTER_S = 2.0
"""A participant told to try again (503) does so this much later [s] (reading the
notice and clicking again) ..."""
AGAIN_TRIES = 15
"""... this many times at most: half a minute, longer than a database restart or a
session freed on a full server usually takes, shorter than a person's patience."""


class RefusedError(RuntimeError):
    """The server refused what a participant's page asks for."""


class UnreachableError(RefusedError):
    """The server does not answer at all (not running, the wrong address, the network)."""


class TryAgainError(RefusedError):
    """The server says to try again in a moment (503); it has changed nothing."""


@dataclass
class Api:
    """The participant API at ``url`` for the participant with ``token``."""

    url: str
    token: str
    latencies_s: list[float] = field(default_factory=list)
    """Each request's time to its answer [s]."""
    notices: int = 0
    """Answers that said to try again in a moment (503), each tried again."""

    @property
    def base(self) -> str:
        return f"{self.url.rstrip('/')}/api/p/{quote(self.token, safe='')}"

    @property
    def websocket_url(self) -> str:
        parts = urlsplit(self.url)
        scheme = "wss" if parts.scheme == "https" else "ws"
        return f"{scheme}://{parts.netloc}"

    async def where(self) -> dict[str, Any]:
        return await self._call("GET", "")

    async def submit(self, key: str, answers: dict[str, Any]) -> dict[str, Any]:
        return await self._call("POST", f"/steps/{quote(key, safe='')}", answers)

    async def start_trial(self) -> dict[str, Any]:
        return await self._call("POST", "/trial", {})

    async def trial(self) -> dict[str, Any] | None:
        """The running trial, or None when none runs."""
        try:
            return await self._call("GET", "/trial")
        except RefusedError as error:
            if "404" in str(error):
                return None
            raise

    async def _call(self, method: str, path: str, body: dict[str, Any] | None = None) -> dict[str, Any]:
        for _ in range(AGAIN_TRIES):
            try:
                return await asyncio.to_thread(self._request, method, path, body)
            except TryAgainError:
                self.notices += 1
                await asyncio.sleep(AGAIN_AFTER_S)
        return await asyncio.to_thread(self._request, method, path, body)

    def _request(self, method: str, path: str, body: dict[str, Any] | None) -> dict[str, Any]:
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(
            self.base + path, data=data, method=method, headers={"content-type": "application/json"}
        )
        started = time.monotonic()
        try:
            with urllib.request.urlopen(request, timeout=TIMEOUT_S) as response:
                answer = json.loads(response.read())
        except urllib.error.HTTPError as error:
            kind = TryAgainError if error.code == 503 else RefusedError
            raise kind(f"{method} {path or '/'}: {error.code} {_detail(error)}") from None
        except (urllib.error.URLError, OSError) as error:
            reason = getattr(error, "reason", error)
            raise UnreachableError(f"cannot reach {self.url}: {reason}") from None
        except ValueError:
            raise RefusedError(f"{method} {path or '/'}: the answer is not JSON") from None
        finally:
            self.latencies_s.append(time.monotonic() - started)
        if not isinstance(answer, dict):
            raise RefusedError(f"{method} {path or '/'}: the answer is not a JSON object")
        return answer


def _detail(error: urllib.error.HTTPError) -> str:
    try:
        detail = json.loads(error.read()).get("detail")
    except (ValueError, AttributeError):
        return error.reason
    return str(detail)
