"""`pointandgo study ...`: studies made from protocol presets."""

from __future__ import annotations

import typer

app = typer.Typer(help="Studies: create one from a protocol preset.", no_args_is_help=True)
