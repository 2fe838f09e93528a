"""`pointandgo drive` and `pointandgo metrics`: a control system on a scene with physics,
headless, and a trial's metrics from its ticks."""

from __future__ import annotations

import json
import sys
from typing import Annotated, Any

import typer

from controllers import MODES, SYSTEM_NAMES, ControllerError, make_system
from scenes import SCENE_NAMES, SceneError, make_scene
from study.metrics import DEFAULT_PAUSE_S

MAX_DRIVE_S = 3600.0
"""An hour of simulated time is the longest drive (a whole study session)."""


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
