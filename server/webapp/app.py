"""The FastAPI application."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from server.live.session import start_fork_server
from server.live.sessions import LiveSessions
from server.settings import Settings
from server.webapp import error_pages
from server.webapp.routes import input_socket, pages, sessions, viewer
from web import STATIC_DIR

REAP_PERIOD_S = 5.0
"""How often idle live sessions are looked for."""


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        start_fork_server()  # the first participant waits no longer than the others
        reaper = asyncio.create_task(_reap(app.state.sessions))
        try:
            yield
        finally:
            reaper.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await reaper
            app.state.sessions.close_all()

    app = FastAPI(title="pointandgo", lifespan=lifespan)
    app.state.settings = settings
    app.state.sessions = LiveSessions(settings)
    app.state.drivers = input_socket.Drivers()
    error_pages.install(app, settings.max_body_bytes)
    app.include_router(sessions.router)
    app.include_router(input_socket.router)
    app.include_router(viewer.router)
    app.include_router(pages.router)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    return app


async def _reap(live: LiveSessions) -> None:
    while True:
        await asyncio.sleep(REAP_PERIOD_S)
        await asyncio.to_thread(live.close_idle)  # closing waits for processes: not on the loop
