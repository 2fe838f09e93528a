"""The login checks of websockets: for one that wants to make it itself (the guard of
``admin_router`` already refuses a handshake without one), and for an open one that must
end with its login."""

from __future__ import annotations

import asyncio

from starlette.websockets import WebSocket

from server.webapp.security.guard import cookie_login, same_origin
from study.storage.tables import Experimenter


def experimenter_of_websocket(websocket: WebSocket) -> Experimenter | None:
    """The experimenter logged in by the socket's cookie, if the handshake came from this
    site and the login is valid now (not expired, logged out, or its account disabled);
    else None. One indexed read of the database (sync, like the guard)."""
    if not same_origin(websocket):
        return None
    login = cookie_login(websocket)
    return login.experimenter if login is not None else None


LOGIN_RECHECK_S = 1.0
"""How often an open admin socket checks again that its login holds [s]: a logout, an
expiry or a disabled account (the CLI's, from another process) ends it within this.
Each check is one indexed read; an experimenter has a socket or two open."""


async def until_login_ends(websocket: WebSocket) -> None:
    """Return once the login of the socket's cookie (the one its handshake carried) is
    no longer valid: checked every LOGIN_RECHECK_S."""
    while True:
        await asyncio.sleep(LOGIN_RECHECK_S)
        if await asyncio.to_thread(cookie_login, websocket) is None:
            return
