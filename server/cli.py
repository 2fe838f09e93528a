"""The ``pointandgo`` command line."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

# MuJoCo reads MUJOCO_GL when it is first imported; offscreen rendering on a
# machine without a display needs EGL (or OSMesa). Set before importing scenes.
os.environ.setdefault("MUJOCO_GL", "egl")

from scenes import SCENE_NAMES, SceneError, make_scene

app = typer.Typer(help="Point and Go: teleoperation user studies in the browser.", no_args_is_help=True)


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
) -> None:
    """Render a scene at its start (after a seeded reset) to a PNG file, offscreen."""
    from scenes.render import render_scene, save_png

    try:
        built = make_scene(scene)
        built.reset(seed=seed)
        pixels = render_scene(built, camera=camera, width=width, height=height)
    except SceneError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    save_png(pixels, out)
    typer.echo(f"{out}")
