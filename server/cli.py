"""The ``pointandgo`` command line."""

from __future__ import annotations

import json
import logging
import os
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

# MuJoCo reads MUJOCO_GL when it is first imported; offscreen rendering on a
# machine without a display needs EGL (or OSMesa). Set before importing scenes.
os.environ.setdefault("MUJOCO_GL", "egl")

from controllers import MODES, SYSTEM_NAMES, ControllerError, make_system
from scenes import SCENE_NAMES, SceneError, make_scene
from server.commands import admin as admin_commands
from server.commands import analyze as analyze_commands
from server.commands import bot as bot_commands
from server.commands import db as db_commands
from server.commands import demo as demo_commands
from server.commands import export as export_commands
from server.commands import pilot as pilot_commands
from server.commands import study as study_commands
from server.commands import train_scl as train_scl_commands
from study.metrics import DEFAULT_PAUSE_S

MAX_DRIVE_S = 3600.0
"""An hour of simulated time is the longest drive (a whole study session)."""

app = typer.Typer(help="Point and Go: teleoperation user studies in the browser.", no_args_is_help=True)
app.add_typer(admin_commands.app, name="admin")
app.add_typer(db_commands.app, name="db")
app.add_typer(study_commands.app, name="study")
app.command(name="export")(export_commands.export)
app.command(name="analyze")(analyze_commands.analyze_command)
app.command(name="demo-study")(demo_commands.demo_study)
app.command(name="train-scl")(train_scl_commands.train_scl)
app.command(name="bot")(bot_commands.bot)
app.command(name="pilot")(pilot_commands.pilot)


@app.command()
def scenes() -> None:
    """Print the task scene names, one per line."""
    for name in SCENE_NAMES:
        typer.echo(name)


@app.command()
def render(
    scene: Annotated[str, typer.Option(help=f"Scene name: {', '.join(SCENE_NAMES)}.")],
    out: Annotated[Path, typer.Option(help="PNG file to write.")],
    camera: Annotated[str, typer.Option(help="MuJoCo camera name.")] = "user_view",
    seed: Annotated[int, typer.Option(help="Seed of the start pose noise.")] = 0,
    width: Annotated[int, typer.Option(help="Picture width [px], at most 1280.")] = 1280,
    height: Annotated[int, typer.Option(help="Picture height [px], at most 800.")] = 800,
    frames: Annotated[
        str | None, typer.Option(help=f"Draw this control system's frames: {', '.join(SYSTEM_NAMES)}.")
    ] = None,
    cues: Annotated[
        bool, typer.Option("--cues", help="Draw the live view's drop line and jaw line, as the view does.")
    ] = False,
    colors: Annotated[
        int | None, typer.Option(min=2, max=256, help="Save in a palette of this many colours (smaller).")
    ] = None,
) -> None:
    """Render a scene at its start (after a seeded reset) to a PNG file, offscreen."""
    from scenes.render import render_scene, save_png
    from server.live.cues import CueFinder
    from server.pictures import cue_rods, frame_arrows

    try:
        built = make_scene(scene)
        q_start = built.reset(seed=seed)
        arrows = []
        if frames is not None:
            system = make_system(frames, scene=scene)
            system.reset(q_start)
            arrows = frame_arrows(system)
        rods = cue_rods(CueFinder(built.model).find(built.data)) if cues else []
        pixels = render_scene(built, camera=camera, width=width, height=height, arrows=arrows, rods=rods)
    except (SceneError, ControllerError) as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    save_png(pixels, out, colors)
    typer.echo(f"{out}")


@app.command(name="drive")
def drive_command(
    scene: Annotated[str, typer.Option(help=f"Scene name: {', '.join(SCENE_NAMES)}.")],
    system: Annotated[str, typer.Option(help=f"Control system: {', '.join(SYSTEM_NAMES)}.")],
    seed: Annotated[int, typer.Option(help="Seed of the start pose noise.")] = 0,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Start exactly at the home pose.")] = False,
    inputs: Annotated[
        typer.FileText | None, typer.Option(help='JSON lines {"t", "axes", "buttons"}; - for stdin.')
    ] = None,
    duration: Annotated[
        float | None, typer.Option(help="Simulated seconds (default: last input t + 1, or 5).")
    ] = None,
    modes: Annotated[str, typer.Option(help="Modes allowed, comma-separated (ablations).")] = ",".join(MODES),
    control: Annotated[
        str | None,
        typer.Option(help='ControlSettings fields as JSON, e.g. {"alpha_rad": 0.785} (default: defaults).'),
    ] = None,
    scene_options: Annotated[
        str | None, typer.Option(help="The task's options, a JSON object (a study trial's scene_options).")
    ] = None,
) -> None:
    """Run a control system on a scene with physics, headless: joystick JSON lines in,
    one JSON line per control tick out. With a study trial's seed, modes, control
    settings and scene options, its logged inputs drive the same trial again."""
    from server.drive import InputError, drive, parse_inputs, tick_json
    from server.live.errors import SessionRefusedError
    from server.live.session_options import check_scene_options, control_settings
    from server.teleop import Teleoperation

    try:
        lines = parse_inputs(inputs) if inputs is not None else []
        if duration is not None and not (0.0 < duration <= MAX_DRIVE_S):
            raise InputError(f"duration must be in (0, {MAX_DRIVE_S}] s, got {duration}")
        seconds = duration if duration is not None else (lines[-1].t + 1.0 if lines else 5.0)
        settings = control_settings(_numbers("--control", _json_object("--control", control)))
        options = _json_object("--scene-options", scene_options) or {}
        check_scene_options(scene, options)
        teleop = Teleoperation(
            make_scene(scene, **options),
            make_system(system, settings, modes=tuple(modes.split(",")), scene=scene),
        )
    except (InputError, SceneError, ControllerError, SessionRefusedError) as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    for tick in drive(teleop, lines, seconds, seed=seed, noise=not no_noise):
        typer.echo(tick_json(tick))


@app.command()
def metrics(
    pause_ms: Annotated[
        float, typer.Option(min=1.0, max=10_000.0, help="Shortest neutral stick that counts as a pause.")
    ] = 1000 * DEFAULT_PAUSE_S,
) -> None:
    """A trial's metrics from its tick records (JSON lines on standard input: a `drive`
    run or a trial's exported log), as one JSON object."""
    from study.metrics import MetricsError, trial_metrics

    try:
        records = [_json_line(number, line) for number, line in enumerate(sys.stdin, start=1) if line.strip()]
        result = trial_metrics(records, pause_threshold_s=pause_ms / 1000)
    except MetricsError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    typer.echo(json.dumps(result.as_record()))


@app.command()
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


def _json_object(option: str, text: str | None) -> dict[str, Any] | None:
    from server.drive import InputError

    if text is None:
        return None
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        raise InputError(f'{option} is not JSON: give an object such as {{"name": value}}') from None
    if not isinstance(value, dict):
        raise InputError(f"{option} must be a JSON object, got {type(value).__name__}")
    return value


def _numbers(option: str, values: dict[str, Any] | None) -> dict[str, float] | None:
    from server.drive import InputError

    if values is None:
        return None
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"{option}: {name} must be a number, got {json.dumps(value)}")
    return values


def _json_line(number: int, line: str) -> dict[str, object]:
    from study.metrics import MetricsError

    try:
        record = json.loads(line)
    except json.JSONDecodeError:
        raise MetricsError(f"line {number} is not JSON") from None
    if not isinstance(record, dict):
        raise MetricsError(f"line {number} is not a JSON object")
    return record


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


if __name__ == "__main__":
    app()
