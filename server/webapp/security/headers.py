"""The middleware that puts the security headers on every HTTP answer of the app: the
ones server/webapp/security/policies.py gives the answer's path and type."""

from __future__ import annotations

from starlette.datastructures import MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.webapp.security.policies import headers_for


class SecurityHeaders:
    """Adds :func:`policies.headers_for` to each HTTP answer as it starts (pages,
    JSON, static files, redirects and error pages alike; websockets have none)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        path = scope["path"]

        async def with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                headers.update(headers_for(path, headers.get("content-type", "")))
            await send(message)

        await self.app(scope, receive, with_headers)
