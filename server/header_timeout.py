"""uvicorn's HTTP/1.1 protocol (h11) with a deadline for each request's headers.

uvicorn times out a connection only between requests (``timeout_keep_alive``, armed
when a response is complete, and cancelled by the first byte of the next request):
a connection that opens and sends half a request line, or a byte of headers now and
then, is held for ever, and a few thousand of them hold every file descriptor the
server has (slowloris). Here every request's line and headers must be in within
``header_timeout_s`` of the connection opening or of the last response; else the
connection is closed. The body, and a websocket once upgraded, are not timed here
(the reverse proxy's body timeout, the websocket's pings).
"""

from __future__ import annotations

import asyncio

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol


class HeaderDeadlineProtocol(H11Protocol):
    """H11Protocol that closes a connection whose request headers are late."""

    header_timeout_s: float = 10.0
    """Set by :func:`with_header_timeout` (uvicorn makes the protocol itself, without
    arguments of ours)."""

    _header_timer: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._await_headers()

    def data_received(self, data: bytes) -> None:
        super().data_received(data)
        if self.conn.their_state is not h11.IDLE:  # a request's headers are in (or it upgraded)
            self._stop_timer()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing() and self.conn.their_state is h11.IDLE:
            self._await_headers()  # the next request's, on a kept-alive connection

    def connection_lost(self, exc: Exception | None) -> None:
        self._stop_timer()
        super().connection_lost(exc)

    def _await_headers(self) -> None:
        self._stop_timer()
        self._header_timer = self.loop.call_later(self.header_timeout_s, self._headers_late)

    def _stop_timer(self) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
            self._header_timer = None

    def _headers_late(self) -> None:
        self._header_timer = None
        if not self.transport.is_closing() and self.conn.their_state is h11.IDLE:
            self.logger.info(
                "Closed a connection whose request headers took over %g s.", self.header_timeout_s
            )
            self.transport.close()


def with_header_timeout(timeout_s: float) -> type[HeaderDeadlineProtocol]:
    """The protocol class for ``uvicorn.run(http=...)`` with this deadline [s]."""
    return type("HeaderDeadlineProtocol", (HeaderDeadlineProtocol,), {"header_timeout_s": timeout_s})
