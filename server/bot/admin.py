"""An experimenter's side of the server over HTTP, as the load benchmark
(benchmarks/bots.py) and the bots' fault tests watch the server: logged in through
the login form, reading the live sessions' health (GET /api/admin/live-sessions)."""

from __future__ import annotations

import http.cookiejar
import json
import re
import urllib.parse
import urllib.request
from typing import Any

from server.bot.client import TIMEOUT_S, RefusedError

FORM_TOKEN = re.compile(r'name="csrf_token" value="([^"]+)"')


class AdminApi:
    """The experimenter ``name`` logged in at ``url`` (its cookie kept)."""

    def __init__(self, url: str, name: str, password: str) -> None:
        self.url = url.rstrip("/")
        cookies = urllib.request.HTTPCookieProcessor(http.cookiejar.CookieJar())
        self._opener = urllib.request.build_opener(cookies)
        with self._opener.open(f"{self.url}/admin/login", timeout=TIMEOUT_S) as page:
            found = FORM_TOKEN.search(page.read().decode())
        if found is None:
            raise RefusedError("the login page has no form token")
        form = {"name": name, "password": password, "csrf_token": found.group(1), "next": ""}
        body = urllib.parse.urlencode(form).encode()
        with self._opener.open(f"{self.url}/admin/login", body, timeout=TIMEOUT_S) as answer:
            landed = answer.geturl()
        if "/admin/login" in landed:
            raise RefusedError(f"the login as {name} was refused")

    def live_sessions(self) -> list[dict[str, Any]]:
        """Every live session the server runs, with its health (routes/admin/health.py)."""
        with self._opener.open(f"{self.url}/api/admin/live-sessions", timeout=TIMEOUT_S) as answer:
            return list(json.loads(answer.read())["sessions"])
