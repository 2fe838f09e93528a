"""The ``pointandgo`` command line: each command is a module of server/commands/,
imported only when the command runs."""

from __future__ import annotations

import difflib
import importlib
import os
from typing import TYPE_CHECKING

import typer
from typer.core import TyperGroup

if TYPE_CHECKING:  # the click of Typer's groups (its own copy since typer 0.26)
    from typer import _click as click

# MuJoCo reads MUJOCO_GL when it is first imported; offscreen rendering on a
# machine without a display needs EGL (or OSMesa). Set before any command imports scenes.
os.environ.setdefault("MUJOCO_GL", "egl")

COMMAND_MODULES = {
    "serve": "server.commands.serve:serve",
    "scenes": "server.commands.render:scenes",
    "render": "server.commands.render:render",
    "drive": "server.commands.drive:drive_command",
    "metrics": "server.commands.drive:metrics",
    "admin": "server.commands.admin:app",
    "db": "server.commands.db:app",
    "study": "server.commands.study:app",
    "export": "server.commands.export:export",
    "analyze": "server.commands.analyze:analyze_command",
    "demo-study": "server.commands.demo:demo_study",
    "train-scl": "server.commands.train_scl:train_scl",
    "bot": "server.commands.bot:bot",
    "pilot": "server.commands.pilot:pilot",
}
"""Each command's module and its Typer app of subcommands, or its function. A module is
imported only when its command runs (or the help lists them all): `pointandgo bot`
imports neither the study's database nor pandas (1.3 s of CPU to start where it took
2.6), and `pointandgo db upgrade` no physics."""


class _CommandModules(TyperGroup):
    """The top-level command group, of COMMAND_MODULES."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMAND_MODULES)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMAND_MODULES:
            # Typer suggests a near name from the commands a group holds: this one holds none.
            near = difflib.get_close_matches(cmd_name, COMMAND_MODULES)
            if near and not ctx.resilient_parsing:
                ctx.fail(f"No such command {cmd_name!r}. Did you mean {', '.join(map(repr, near))}?")
            return None
        module, attribute = COMMAND_MODULES[cmd_name].split(":")
        found = getattr(importlib.import_module(module), attribute)
        if isinstance(found, typer.Typer):
            command: click.Command = typer.main.get_group(found)
        else:  # a command's function: an app of it alone
            alone = typer.Typer(add_completion=False)
            alone.command(name=cmd_name)(found)
            command = typer.main.get_command(alone)
        command.name = cmd_name
        return command


app = typer.Typer(
    cls=_CommandModules, help="Point and Go: teleoperation user studies in the browser.", no_args_is_help=True
)


@app.callback()
def _commands() -> None:
    """The group's own options: none (Typer makes a group of an app with a callback)."""


if __name__ == "__main__":
    app()
