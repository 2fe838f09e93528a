"""`pointandgo scenes` and `pointandgo render`: the task scenes, and a picture of one at
its start."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from controllers import SYSTEM_NAMES, ControllerError, make_system
from scenes import SCENE_NAMES, SceneError, make_scene


def scenes() -> None:
    """Print the task scene names, one per line."""
    for name in SCENE_NAMES:
        typer.echo(name)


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
