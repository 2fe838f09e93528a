"""Each live session's 3D view: viser's client page, and its websocket relayed to the
session's own viser server on loopback (one public port; each participant sees only
their own scene).

The page never chooses its server. viser's client connects to the server its URL's
``?websocket=`` names and runs what that server sends (JavaScript included) on this
site's origin, so a view page's URL that names another server is refused (400), and
no page of this app passes one: without it the client connects to its own page's
address, ws(s) for http(s) and without the trailing slash, which is where each view's
socket is served (``/viewer/{token}`` for the page ``/viewer/{token}/``). The page's
Content-Security-Policy (server/webapp/security/policies.py) lets it connect only to
this site.

The relay is view-only, for the participant's own view as for an experimenter's (one
spectating a trial, or watching a replay): of what a browser's viser client sends,
only its camera goes to viser (:data:`VIEW_ONLY_MESSAGES`), which keeps it per
client: each report well-formed and paced (server/webapp/camera_relay.py).
Everything else the client can send is dropped: none of it is needed to see
the scene, and some of it acts on the server (a share-link request makes viser open
a public tunnel to the view; a GUI update, a click or an upload runs callbacks).

Each view also has a second view, from above (server/live/cameras.py): the page
``/viewer/{token}/inset/`` and its socket ``/viewer/{token}/inset``. Its camera is
the server's: the page is answered only with exactly the URL parameters that start
viser's client at :data:`~server.live.cameras.ABOVE` (any other request is redirected
to them), and its relay passes nothing the client sends, its camera included, so the
session's viser server never sees (nor bounds) the second view's camera.

Each view open is counted on its session (``LiveSession.watching``), a spectator's
too: the session makes display frames only while one is.

The main view's page names no camera either (viser's client would let its URL's
``initialCamera*`` win over the server's start): a URL with anything but its own
socket and the live page's pixel ratio is redirected to the bare page (:func:`exact_query`).

viser's own control panel (the socket's address, "Save Canvas", "Reset View", "Dev
Settings", the scene tree; a bottom sheet on a narrow screen) is never shown, on any
screen size: every view page carries :data:`PANEL_HIDDEN`.
"""

from __future__ import annotations

import asyncio
import contextlib
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from urllib.parse import parse_qsl, urlsplit

import websockets
from fastapi import APIRouter, HTTPException, Request, WebSocket, WebSocketDisconnect, status
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from server.live.cameras import ABOVE
from server.live.errors import SessionError
from server.webapp.camera_relay import LatestCamera, ReportPace, camera_report
from server.webapp.deps import SessionDep
from server.webapp.routes.input_socket import CLOSE_SESSION_ENDED, Closing, close_with, closing_for
from server.webapp.security.viser_client import CLIENT_HTML
from server.webapp.security.websockets import until_login_ends

router = APIRouter(tags=["viewer"])

SERVER_PARAMETER = "websocket"
RECORDING_PARAMETER = "playbackPath"
"""viser's client plays a recording from the address this names (a recording can run
JavaScript too): no page of this app uses it."""
ELSEWHERE = (
    "This 3D view connects only to its own socket on this server: open it without a"
    " websocket parameter (the page chooses its socket itself)."
)
NO_RECORDING = "This 3D view shows only this server's scene: open it without a playbackPath parameter."
SUBPROTOCOL_PREFIX = "viser-v"
CLOSE_NO_VIEWER = 4404
NO_VIEWER = "This server runs without a 3D view."
CLOSE_TOO_MANY_VIEWS = 4429
TOO_MANY_VIEWS = "This session's views are open in other tabs: close one of them."
MAX_VIEWS_PER_SESSION = 8
"""A participant's view sockets open at once, at most, per session: a trial page has two
(the seat's and the one above), a reload's new page may open its two before the old
page's have closed, and viser's client tries again at once when refused. Their camera
reports share one pace (:class:`ReportPace`); an idle socket costs the session little
(150 of them: 0.995 of real time), but a tab left open is no view to keep."""
LOGIN_ENDED = Closing(4401, "Your login has ended (logged out, expired or disabled): log in again to watch.")
"""How an experimenter's view closes when its login ends while it is open."""
VIEW_ONLY_MESSAGES = frozenset({"ViewerCameraMessage"})
"""What a browser's viser client may send on: its camera, which viser keeps per client
(viser 1.1.1's client also sends clicks, pointer and drag events, GUI updates, file
uploads and share-link requests: each could act on the server, so none goes through)."""
VIEW_ONLY_MAX_BYTES = 4096
"""A camera message is about 200 bytes (msgpack); anything larger is dropped unread."""
NOTHING_FORWARDED: frozenset[str] = frozenset()
"""What the second view's relay passes on: nothing (its camera is the server's)."""
PANEL_HIDDEN = (
    "<style>"
    "#root * { visibility: hidden !important; }"
    " #root canvas { visibility: visible !important; }"
    " #root .mantine-Paper-root { display: none !important; }"
    "</style>"
)
"""Only the scene's canvas is seen, and only it takes the pointer (a hidden element is
not hit nor focused). viser draws its panel (floating, docked, or on a screen at most
its ``xs`` breakpoint wide a bottom sheet) and its notices in Mantine elements within
``#root``; the bottom sheet and the floating panel, Mantine Papers, also give up their
room. The panel stays in the page, unseen: the view's "reset view" presses viser's own
(web/static/view-layout.js)."""
VIEW_PAGE_HTML = CLIENT_HTML.replace("</head>", f"{PANEL_HIDDEN}</head>", 1)
INSET_QUERY = dict(parse_qsl(ABOVE.client_query()))
PIXEL_RATIO_PARAMETER = "fixedDpr"
"""The live page asks the main view to draw fewer pixels with this (web/static/live.js)."""
MAX_PIXEL_RATIO = 8.0
"""No screen has more device pixels per CSS pixel than this (4 on the densest phones)."""
MIN_PIXEL_RATIO = 0.1
"""The live page's least (a quarter of the pixels of a screen at 50 % zoom: 0.125)."""
PLAIN_DECIMAL = re.compile(r"[0-9]{1,3}(\.[0-9]{1,20})?")
"""A ratio as the live page writes it: ASCII digits and a point only (Python's float also
reads "0_8" or Arabic-Indic digits, which viser's client's parseFloat does not)."""
MAIN_EXTRAS = frozenset({SERVER_PARAMETER, PIXEL_RATIO_PARAMETER})
"""What the main view's URL may carry: its own socket (viser's client writes it into the
URL once connected, so a reload asks for it) and the live page's pixel ratio."""
INSET_EXTRAS = frozenset({SERVER_PARAMETER})
"""What the second view's URL may carry besides its camera (the live page lowers only
the main view's pixels)."""


def client_page(request: Request) -> HTMLResponse:
    """viser's client, for the view page ``request`` asks for; 400 (in words) if its URL
    would send the client to another server than its own socket, or to a recording."""
    if RECORDING_PARAMETER in request.query_params:
        raise HTTPException(status.HTTP_400_BAD_REQUEST, NO_RECORDING)
    named = request.query_params.getlist(SERVER_PARAMETER)
    if any(not own_socket(request, value) for value in named):
        raise HTTPException(status.HTTP_400_BAD_REQUEST, ELSEWHERE)
    return HTMLResponse(VIEW_PAGE_HTML)


def own_socket(request: Request, value: str) -> bool:
    """Whether ``value`` is the view page's own socket, where viser's client connects
    without the parameter (it writes that address into the page's URL once it has
    connected, so a reload of the view asks for it)."""
    url = urlsplit(value)
    return (
        url.scheme in ("ws", "wss")
        and url.netloc == request.url.netloc
        and url.path == request.url.path.removesuffix("/")
        and not url.query
        and not url.fragment
    )


@router.get("/viewer/{token}/", response_class=HTMLResponse)
def viewer_page(request: Request, session: SessionDep) -> Response:
    """The main view's page, at the server's camera only: its URL names no camera (viser's
    client would let one win over the server's start)."""
    if session.viewer_port is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, NO_VIEWER)
    page = client_page(request)
    if not exact_query(request, {}, MAIN_EXTRAS):
        return RedirectResponse(request.url.path, status.HTTP_307_TEMPORARY_REDIRECT)
    return page


@router.get("/viewer/{token}/inset/", response_class=HTMLResponse)
def inset_page(request: Request, session: SessionDep) -> Response:
    """The second view's page, at the server's camera only."""
    if session.viewer_port is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, NO_VIEWER)
    return inset_client_page(request)


def inset_client_page(request: Request) -> Response:
    """viser's client for a second view: a request without the server's camera (or with
    another) is redirected to it."""
    if not exact_query(request, INSET_QUERY, INSET_EXTRAS):
        at_above = f"{request.url.path}?{ABOVE.client_query()}"
        return RedirectResponse(at_above, status.HTTP_307_TEMPORARY_REDIRECT)
    return client_page(request)


def exact_query(request: Request, wanted: dict[str, str], extras: frozenset[str]) -> bool:
    """Whether ``request``'s URL parameters are exactly ``wanted`` (each once, with its
    value), besides only ``extras``, each at most once: viser's client reads a parameter's
    first value, Starlette its last, so a name given twice is refused, as is any other of
    the client's options (its camera's, among others)."""
    pairs = parse_qsl(request.url.query, keep_blank_values=True)
    given = dict(pairs)
    if len(given) != len(pairs):
        return False
    if PIXEL_RATIO_PARAMETER in given and not pixel_ratio(given[PIXEL_RATIO_PARAMETER]):
        return False
    return {name: value for name, value in given.items() if name not in extras} == wanted


def pixel_ratio(value: str) -> bool:
    """Whether ``value`` is a pixel ratio the live page may ask of the view."""
    return PLAIN_DECIMAL.fullmatch(value) is not None and MIN_PIXEL_RATIO <= float(value) <= MAX_PIXEL_RATIO


async def accept_viewer(websocket: WebSocket) -> str | None:
    """Accept the browser's socket with viser's subprotocol (the one it offers); the protocol."""
    offered = websocket.scope.get("subprotocols", [])
    protocol = next((p for p in offered if p.startswith(SUBPROTOCOL_PREFIX)), None)
    await websocket.accept(subprotocol=protocol)
    return protocol


@router.websocket("/viewer/{token}")
async def viewer_socket(websocket: WebSocket, token: str) -> None:
    """Accepted first, always: a view of a session that does not exist or has ended is
    then closed with the input socket's codes and reasons (never refused at the handshake)."""
    await view_socket(websocket, token, VIEW_ONLY_MESSAGES)


@router.websocket("/viewer/{token}/inset")
async def inset_socket(websocket: WebSocket, token: str) -> None:
    """The second view's socket: as the view's, passing nothing on."""
    await view_socket(websocket, token, NOTHING_FORWARDED)


async def view_socket(websocket: WebSocket, token: str, forwarded: frozenset[str]) -> None:
    """A participant's view of session ``token``, relayed passing on ``forwarded``."""
    protocol = await accept_viewer(websocket)
    try:
        session = websocket.app.state.sessions.get(token)
    except SessionError as error:
        await close_with(websocket, closing_for(error))
        return
    if session.viewer_port is None:
        await websocket.close(code=CLOSE_NO_VIEWER, reason=NO_VIEWER)
        return
    with _one_more_view(token) as pace:
        if pace is None:
            await websocket.close(code=CLOSE_TOO_MANY_VIEWS, reason=TOO_MANY_VIEWS)
            return
        with session.watching():  # the session makes frames while someone watches
            relayed = await relay(websocket, session.viewer_port, protocol, forwarded=forwarded, pace=pace)
        if not relayed:
            await websocket.close(code=CLOSE_SESSION_ENDED, reason=str(session.ended_error()))
            return
    if session.ended:  # its view went with it: tell the page why, as the input socket does
        await close_with(websocket, closing_for(session.ended_error()))


@dataclass
class _Views:
    """A session's participant view sockets open now, and the pace their camera reports share."""

    count: int = 0
    pace: ReportPace = field(default_factory=ReportPace)


_views: dict[str, _Views] = {}
"""Per session token with a view socket open (this process's)."""


def open_views(token: str) -> int:
    """The participant's view sockets of session ``token`` open now."""
    views = _views.get(token)
    return views.count if views is not None else 0


@contextlib.contextmanager
def _one_more_view(token: str) -> Iterator[ReportPace | None]:
    """Counts a view socket of session ``token`` while the block runs; the pace its camera
    reports share with the session's other sockets, or None past MAX_VIEWS_PER_SESSION
    (not counted, and to be closed)."""
    views = _views.setdefault(token, _Views())
    if views.count >= MAX_VIEWS_PER_SESSION:
        yield None
        return
    views.count += 1
    try:
        yield views.pace
    finally:
        views.count -= 1
        if not views.count:
            del _views[token]


async def watch(websocket: WebSocket, protocol: str | None, viewer_port: int | None, ended: Closing) -> None:
    """An experimenter's view of a viser server (a live trial's, a replay's): relayed until
    it ends, then the socket is closed with ``ended``; closed at once without a view. It
    lasts no longer than the experimenter's login: once that has ended (logged out,
    expired, the account disabled) the socket is closed with :data:`LOGIN_ENDED`, within
    LOGIN_RECHECK_S."""
    if viewer_port is None:
        await websocket.close(code=CLOSE_NO_VIEWER, reason=NO_VIEWER)
        return
    login = asyncio.create_task(until_login_ends(websocket))
    try:
        await relay(websocket, viewer_port, protocol, stop=login)
    finally:
        login_ended = login.done() and not login.cancelled()
        login.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await login
    await close_with(websocket, LOGIN_ENDED if login_ended else ended)


async def relay(
    websocket: WebSocket,
    viewer_port: int,
    protocol: str | None,
    stop: asyncio.Future[None] | None = None,
    forwarded: frozenset[str] = VIEW_ONLY_MESSAGES,
    pace: ReportPace | None = None,
) -> bool:
    """Relay an accepted browser socket and the viser server on ``viewer_port``, passing
    on only the ``forwarded`` kinds of the client's messages (view-only), until either
    side ends, or ``stop`` is done (the caller's to cancel). False if the
    viser server could not be reached (its process has just ended); the caller closes
    the browser's socket."""
    protocols = [websockets.Subprotocol(protocol)] if protocol else None
    # No compression on the loopback leg: viser would deflate each frame only for
    # the relay to inflate it again on the same machine (the browser leg keeps it).
    try:
        upstream = await websockets.connect(
            f"ws://127.0.0.1:{viewer_port}", subprotocols=protocols, max_size=None, compression=None
        )
    except (OSError, websockets.InvalidHandshake):
        return False
    async with upstream:
        relays = [
            asyncio.create_task(_to_browser(upstream, websocket)),
            asyncio.create_task(forward_view_only(websocket, upstream, forwarded, pace)),
        ]
        ends: list[asyncio.Future[None]] = [*relays, *([stop] if stop is not None else [])]
        await asyncio.wait(ends, return_when=asyncio.FIRST_COMPLETED)
        for task in relays:
            task.cancel()
            with contextlib.suppress(
                asyncio.CancelledError, WebSocketDisconnect, websockets.ConnectionClosed
            ):
                await task
    return True


async def _to_browser(upstream: websockets.ClientConnection, websocket: WebSocket) -> None:
    with contextlib.suppress(websockets.ConnectionClosed, WebSocketDisconnect, RuntimeError):
        async for message in upstream:
            if isinstance(message, bytes):
                await websocket.send_bytes(message)
            else:
                await websocket.send_text(message)


async def forward_view_only(
    websocket: WebSocket,
    upstream: websockets.ClientConnection,
    forwarded: frozenset[str] = VIEW_ONLY_MESSAGES,
    pace: ReportPace | None = None,
) -> None:
    """Only the ``forwarded`` kinds of message go to viser, each well-formed, and camera
    reports at ``pace`` (shared with the session's other sockets; else the socket's own:
    server/webapp/camera_relay.py)."""
    cameras = LatestCamera(pace)
    pacer = asyncio.create_task(cameras.send(upstream.send))
    try:
        with contextlib.suppress(websockets.ConnectionClosed, WebSocketDisconnect):
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    return
                data = message.get("bytes")
                if data is not None and view_only_message(data, forwarded):
                    cameras.put(data)
    finally:
        pacer.cancel()
        with contextlib.suppress(asyncio.CancelledError, websockets.ConnectionClosed):
            await pacer


def view_only_message(data: bytes, forwarded: frozenset[str] = VIEW_ONLY_MESSAGES) -> bool:
    """Whether a viser client's message (msgpack, with its ``type``) may go to viser: of
    the ``forwarded`` kinds (only a camera report can be), and well-formed."""
    if len(data) > VIEW_ONLY_MAX_BYTES or "ViewerCameraMessage" not in forwarded:
        return False
    return camera_report(data) is not None
