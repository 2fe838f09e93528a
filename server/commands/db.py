"""`pointandgo db ...`: the study database's schema."""

from __future__ import annotations

import typer

app = typer.Typer(help="The study database: bring its schema up to date.", no_args_is_help=True)
