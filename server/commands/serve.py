"""`pointandgo serve`: the web server, on the study database migrated to the newest schema."""

from __future__ import annotations

import logging
from typing import Annotated

import typer


def serve(
    host: Annotated[str | None, typer.Option(help="Interface to listen on (default: settings).")] = None,
    port: Annotated[int | None, typer.Option(min=1, max=65535, help="Port (default: 8000).")] = None,
) -> None:
    """Migrate the study database to the newest schema, then run the web server: live
    sessions, the participants' pages, their JSON API and input websockets."""
    import uvicorn

    from server.header_timeout import with_header_timeout
    from server.protocols import check_open_studies
    from server.settings import SettingsError, load_settings
    from server.webapp.app import create_app
    from study.errors import PresetError
    from study.storage.database import DatabaseError, upgrade

    logging.getLogger("uvicorn.error").addFilter(_bad_utf8_in_one_line)

    try:
        settings = load_settings()
    except SettingsError as error:  # e.g. production without a secret key: one line, no traceback
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    if host is not None:
        settings = settings.model_copy(update={"host": host})
    if port is not None:
        settings = settings.model_copy(update={"port": port})
    try:
        revision = upgrade(settings.database_url)
        check_open_studies(settings.database_url)  # every open study can still run here
    except (DatabaseError, PresetError) as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    typer.echo(f"study database at revision {revision}", err=True)
    typer.echo(settings.sandbox_summary(), err=True)
    uvicorn.run(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        log_level="info",
        ws_max_size=MAX_WEBSOCKET_FRAME_BYTES,
        http=with_header_timeout(settings.request_header_timeout_s),
    )


MAX_WEBSOCKET_FRAME_BYTES = 1 << 20
"""uvicorn buffers a websocket message whole before the app sees it (16 MiB by
default): 1 MiB is far above what a page or viser's client sends."""


def _bad_utf8_in_one_line(record: logging.LogRecord) -> bool:
    """uvicorn closes a socket that sends invalid UTF-8 as text (1007, before the app
    sees the message) and logs it with a traceback of its own decoding: a warning
    line says all there is to say."""
    if record.getMessage().startswith("Invalid UTF-8"):
        record.exc_info, record.exc_text = None, None
        record.levelno, record.levelname = logging.WARNING, "WARNING"
    return True
