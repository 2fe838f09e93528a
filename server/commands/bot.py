"""`pointandgo bot`: a simulated participant on a participant's link, through the real
interface only (server/bot/)."""

from __future__ import annotations

import asyncio
import secrets
from typing import Annotated
from urllib.parse import urlsplit

import typer

DEFAULT_URL = "http://127.0.0.1:8000"
LINK_PATH = "/p/"


def split_link(link_or_token: str, url: str | None) -> tuple[str, str]:
    """The server's base URL and the participant's token, from a participant's link
    (``https://host/p/TOKEN``) or a bare token (then ``url``, or the default)."""
    parts = urlsplit(link_or_token)
    if parts.scheme in ("http", "https") and LINK_PATH in parts.path:
        token = parts.path.split(LINK_PATH, 1)[1].strip("/").split("/")[0]
        return url or f"{parts.scheme}://{parts.netloc}", token
    if "/" in link_or_token or not link_or_token:
        raise typer.BadParameter("give a participant's link (https://host/p/TOKEN) or a token")
    return url or DEFAULT_URL, link_or_token


def bot(
    link: Annotated[str, typer.Argument(metavar="LINK_OR_TOKEN", help="A participant's link, or its token.")],
    url: Annotated[
        str | None, typer.Option(help=f"The server, for a bare token (default: {DEFAULT_URL}).")
    ] = None,
    seed: Annotated[
        int | None, typer.Option(help="The participant's seed: the same seed, the same person and answers.")
    ] = None,
    speed: Annotated[
        float, typer.Option(min=0.25, max=4.0, help="The person's tempo: reactions and pauses divided by it.")
    ] = 1.0,
    view: Annotated[
        bool,
        typer.Option(
            "--view",
            help="Watch the 3D view a browser gets, and drive by it; without it, only the HUD is seen"
            " and the stick is tried without aim (load without the view's cost).",
        ),
    ] = False,
    json_lines: Annotated[
        bool, typer.Option("--json", help="Print one JSON line per step and trial.")
    ] = False,
) -> None:
    """Do a participant's study as a simulated person: every step through the participant
    API, every trial through the live input socket (and, with --view, the 3D view a
    browser gets). Exits 1, saying why, when the server refuses what a participant's
    page would send."""
    from server.bot.client import Api
    from server.bot.participant import SimulatedParticipant, print_line

    base, token = split_link(link, url)
    person_seed = secrets.randbits(32) if seed is None else seed
    say = print_line if json_lines else None
    participant = SimulatedParticipant(Api(base, token), person_seed, speed=speed, sees_scene=view, say=say)
    visit = asyncio.run(participant.run())
    if visit.error is not None:
        typer.echo(f"stopped: {visit.error}", err=True)
        raise typer.Exit(1)
    if not json_lines:
        trials = sum(1 for line in visit.lines if "outcome" in line)
        typer.echo(f"done: {len(visit.lines) - trials} steps and {trials} trial runs (seed {person_seed})")
