"""The login check for a websocket that wants to make it itself (the guard of
``admin_router`` already refuses a handshake without one)."""

from __future__ import annotations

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
