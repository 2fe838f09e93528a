"""`pointandgo pilot`: an in-silico pilot of a protocol. A study made from a preset
on a database of its own (or on a running server's), simulated participants
(`pointandgo bot`, each in a process of its own) through a real server it starts
(or that one), then the study's export and its analysis: the paper's tables and
plots from simulated participants driving the real interface (docs/bot.md says what
they are and are not)."""

from __future__ import annotations

import asyncio
import contextlib
import json
import sys
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import typer
from sqlmodel import Session

PILOT_CONTACT = "nobody: a pilot's participants are simulated (pointandgo pilot)"
"""The consent page's contact of a pilot study (no real person takes part)."""
BOT_TIMEOUT_S = 6 * 3600.0
"""A bot that has not finished its study in this long is stopped (a whole paper user
study takes a person about an hour and a half)."""


def pilot(
    preset: Annotated[str, typer.Option(help="A built-in preset's name, or a preset's TOML file.")],
    out: Annotated[Path, typer.Option(help="The folder to write in: a new one, or an empty one.")],
    participants: Annotated[
        int | None,
        typer.Option(min=1, max=100, help="Simulated participants (default: one per Latin-square order)."),
    ] = None,
    seed: Annotated[int, typer.Option(help="The study's seed, and the participants' from it.")] = 0,
    parallel: Annotated[int, typer.Option(min=1, max=32, help="Participants at once.")] = 2,
    speed: Annotated[
        float, typer.Option(min=0.25, max=4.0, help="The participants' tempo (pointandgo bot --speed).")
    ] = 1.0,
    url: Annotated[
        str | None,
        typer.Option(
            help="A running server's base URL: the study is made on the database this installation is "
            "configured with (POINTANDGO_DATABASE_URL), which must be that server's.",
        ),
    ] = None,
) -> None:
    """Run an in-silico pilot: a study from PRESET on a SQLite database in OUT
    (pilot.db), simulated participants through a server started for it, then the
    export (OUT/export) and the analysis (OUT/results: Table II, the tests, the
    plots). Each participant's lines are in OUT/bots/CODE.jsonl, the server's log in
    OUT/server.log. With --url, the study is made on the configured database instead
    and the participants go through the server at URL, which must run on it. Exits 1
    when a participant did not finish (after the export and the analysis of what was
    done), 2 when the pilot could not start."""
    from controllers import SYSTEM_NAMES
    from server.background import running_server
    from server.commands.analyze import analyze_command
    from server.protocols import runnable
    from server.settings import Settings
    from study.errors import StudyError
    from study.export.bundle import write_bundle
    from study.participants.enrolment import create_study
    from study.protocol.counterbalance import williams_square
    from study.protocol.presets import PRESET_NAMES, load_preset, load_preset_file
    from study.storage.database import make_engine, upgrade

    if out.exists() and any(out.iterdir()):
        raise typer.BadParameter(f"{out} is not empty", param_hint="--out")
    out.mkdir(parents=True, exist_ok=True)
    database_url = Settings().database_url if url else f"sqlite:///{(out / 'pilot.db').resolve()}"
    try:
        loaded = load_preset(preset) if preset in PRESET_NAMES else load_preset_file(Path(preset))
        usable = runnable(loaded)
        count = len(williams_square(len(usable.systems))) if participants is None else participants
        upgrade(database_url)
        engine = make_engine(database_url)
        with Session(engine) as session:
            study, enrolled = create_study(
                session,
                usable,
                count,
                known_systems=SYSTEM_NAMES,
                seed=seed,
                name=f"Pilot: {usable.title}",
                demo=True,
                contact=PILOT_CONTACT,
            )
            assert study.id is not None
            study_id = study.id
            people = [(p.code, p.token) for p in enrolled]
    except (StudyError, OSError) as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    typer.echo(f"study {study_id}: {len(people)} simulated participants, {parallel} at once")
    bots = out / "bots"
    bots.mkdir()
    if url is None:
        environment = {"POINTANDGO_DATABASE_URL": database_url, "POINTANDGO_MAX_SESSIONS": str(2 * parallel)}
        server = running_server(log=out / "server.log", environment=environment)
    else:
        server = _server_at(url.rstrip("/"), people[0][1])
    with server as base_url:
        codes = asyncio.run(_run_bots(base_url, people, seed, speed, parallel, bots))
    for code, status in codes.items():
        typer.echo(f"{code}: {status}")
    with Session(engine) as session:
        bundle = write_bundle(session, study_id, out / "export")
    engine.dispose()
    typer.echo(f"exported: {', '.join(f'{name} {count}' for name, count in bundle.rows.items())} rows")
    analyze_command(out=out / "results", bundle=out / "export")
    unfinished = [code for code, status in codes.items() if status != "finished"]
    if unfinished:
        typer.echo(
            f"error: {len(unfinished)} of {len(codes)} simulated participants did not finish "
            f"({', '.join(unfinished)}): the export and the analysis hold what was done, "
            f"each bot's lines are in {bots}",
            err=True,
        )
        raise typer.Exit(code=1)


@contextlib.contextmanager
def _server_at(url: str, token: str) -> Iterator[str]:
    """``url``, once its server knows the pilot's first participant (so it runs on the
    database the study was made on); else the pilot stops, its study left unstarted."""
    try:
        with urllib.request.urlopen(f"{url}/api/p/{token}", timeout=30):
            pass
    except urllib.error.HTTPError as error:
        if error.code != 404:
            raise
        typer.echo(
            f"error: the server at {url} does not know the pilot's participants: it does not run on "
            "this installation's database (POINTANDGO_DATABASE_URL)",
            err=True,
        )
        raise typer.Exit(code=2) from None
    except OSError as error:
        typer.echo(f"error: no server answers at {url} ({error})", err=True)
        raise typer.Exit(code=2) from None
    yield url


async def _run_bots(
    url: str, people: list[tuple[str, str]], seed: int, speed: float, parallel: int, folder: Path
) -> dict[str, str]:
    """Each participant's bot in a process of its own, ``parallel`` at once: code -> how
    it ended (the bot's last line, or its error)."""
    gate = asyncio.Semaphore(parallel)

    async def one(index: int, code: str, token: str) -> tuple[str, str]:
        async with gate:
            command = [sys.executable, "-m", "server.cli", "bot", f"{url}/p/{token}", "--view", "--json"]
            command += ["--seed", str(seed * 1000 + index), "--speed", str(speed)]
            process = await asyncio.create_subprocess_exec(
                *command, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
            )
            try:
                stdout, stderr = await asyncio.wait_for(process.communicate(), BOT_TIMEOUT_S)
            except TimeoutError:
                process.kill()
                return code, f"stopped after {BOT_TIMEOUT_S:.0f} s"
            (folder / f"{code}.jsonl").write_bytes(stdout)
            lines = stdout.decode().splitlines()
            last = json.loads(lines[-1]) if lines else {}
            if process.returncode != 0:
                return code, f"error: {last.get('error') or stderr.decode().strip()[-300:]}"
            return code, str(last.get("status", "?"))

    done = await asyncio.gather(*(one(i, code, token) for i, (code, token) in enumerate(people)))
    return dict(done)
