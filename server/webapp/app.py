"""The FastAPI application."""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from server.instances.registry import InstanceRegistry
from server.instances.signing import signing_key
from server.live.sessions import LiveSessions
from server.playback.registry import Playbacks
from server.settings import Settings
from server.simprocess.fork_server import start_fork_server
from server.trials.recorder import TRANSIENT, Recorder
from server.trials.runner import TrialRunner
from server.webapp import error_pages
from server.webapp.openapi import describe_refusals
from server.webapp.routes import (
    admin,
    healthz,
    input_socket,
    pages,
    participant_api,
    participant_pages,
    sessions,
    viewer,
)
from server.webapp.security.headers import SecurityHeaders
from study.storage.database import DatabaseError, current_revision, head_revision, make_engine
from web import STATIC_DIR

log = logging.getLogger(__name__)

REAP_PERIOD_S = 5.0
"""How often idle live sessions (and replays) are looked for."""
TRIAL_WATCH_PERIOD_S = 1.0
"""How often running trials are checked: a trial whose session died, or whose page
has been away for longer than the grace, is interrupted within this of it."""


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app on ``settings.database_url``, which must be at the schema's head
    (`pointandgo serve` and `pointandgo db upgrade` migrate it)."""
    settings = settings or Settings()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        start_fork_server()  # the first participant waits no longer than the others
        await asyncio.to_thread(_require_head, settings.database_url)
        here = InstanceRegistry(
            app.state.engine, settings.instance, app.state.signing_key, expiry_s=settings.instance_expiry_s
        )
        await asyncio.to_thread(here.register)  # before any trial is touched
        try:
            recorder = Recorder(app.state.engine)
            trials = TrialRunner(app.state.sessions, app.state.engine, recorder, settings, here)
            app.state.recorder, app.state.trials = recorder, trials
            await asyncio.to_thread(trials.interrupt_left_running)
            jobs = [
                asyncio.create_task(_reap(app.state.sessions)),
                asyncio.create_task(_reap(app.state.playbacks)),
                asyncio.create_task(_watch_trials(trials, app.state.drivers)),
                asyncio.create_task(_heartbeat(here, settings.instance_heartbeat_s)),
                asyncio.create_task(_sync(trials, settings.instance_heartbeat_s)),
            ]
            try:
                yield
            finally:
                for job in jobs:
                    job.cancel()
                for job in jobs:
                    with contextlib.suppress(asyncio.CancelledError):
                        await job
                await asyncio.to_thread(trials.close)  # interrupts the running trials, with their logs
                await asyncio.to_thread(recorder.close)
                app.state.sessions.close_all()
                await asyncio.to_thread(app.state.playbacks.close_all)
        finally:
            await asyncio.to_thread(here.close)  # gone at once: its participants go elsewhere
        app.state.engine.dispose()

    # FastAPI's API description (/docs, /redoc, /openapi.json) is for developers: it
    # lists every route, and its pages load scripts from a CDN. Not in production.
    described = settings.environment == "development"
    app = FastAPI(
        title="pointandgo",
        lifespan=lifespan,
        openapi_url="/openapi.json" if described else None,
        docs_url="/docs" if described else None,
        redoc_url="/redoc" if described else None,
    )
    app.state.settings = settings
    app.state.signing_key = signing_key(settings)
    app.state.engine = make_engine(settings.database_url)  # connects at its first use
    app.state.sessions = LiveSessions(settings)
    app.state.drivers = input_socket.Drivers()
    app.state.playbacks = Playbacks(
        idle_timeout_s=settings.session_idle_timeout_s,
        viewer=settings.viewer,
        display_hz=settings.display_hz,
        most=settings.max_playbacks,
        instance=settings.instance,
    )
    error_pages.install(app, settings.max_body_bytes)
    describe_refusals(app)
    app.add_middleware(SecurityHeaders)  # outermost of the app's own: on every answer but a 500
    app.include_router(healthz.router)
    app.include_router(sessions.router)
    app.include_router(input_socket.router)
    app.include_router(viewer.router)
    app.include_router(pages.router)
    app.include_router(participant_api.router)
    app.include_router(participant_pages.router)
    app.include_router(admin.router)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    return app


def _require_head(url: str) -> None:
    """Refuse to run on a database whose schema is not the one this code writes."""
    current, head = current_revision(url), head_revision()
    if current != head:
        raise DatabaseError(
            f"the study database is at revision {current or 'none (never migrated)'}, not at {head}: "
            "run `pointandgo db upgrade` (`pointandgo serve` does it at start)"
        )


async def _reap(live: LiveSessions | Playbacks) -> None:
    """Close the idle live sessions, or playbacks, every REAP_PERIOD_S."""
    while True:
        await asyncio.sleep(REAP_PERIOD_S)
        await asyncio.to_thread(live.close_idle)  # closing waits for processes: not on the loop


async def _heartbeat(here: InstanceRegistry, period_s: float) -> None:
    """Write this instance's heartbeat every ``period_s``, and nothing else, so that no
    other work delays it; a database that does not answer is tried again at the next."""
    while True:
        await asyncio.sleep(period_s)
        try:
            await asyncio.to_thread(here.beat)
        except TRANSIENT as error:
            log.warning("instance %s: no heartbeat written (%s); trying again", here.name, error)
        except Exception:
            log.exception("instance %s: its heartbeat failed", here.name)


async def _sync(trials: TrialRunner, period_s: float) -> None:
    """Settle what the other instances asked of this one or left (TrialRunner.sync), every
    ``period_s``; the ends it finds are stored by the runner's thread."""
    while True:
        await asyncio.sleep(period_s)
        try:
            await asyncio.to_thread(trials.sync)
        except TRANSIENT as error:
            log.warning("the trials of other instances not looked at (%s); trying again", error)
        except Exception:
            log.exception("the trials of other instances could not be looked at")


async def _watch_trials(trials: TrialRunner, drivers: input_socket.Drivers) -> None:
    while True:
        await asyncio.sleep(TRIAL_WATCH_PERIOD_S)
        trials.watch(drivers.present)  # on the loop, which keeps the drivers; it never blocks
