"""`pointandgo demo-study`: a study of simulated participants, to see every admin,
export and results page before running anyone (docs/study.md, "Demo study")."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

import typer

from server.demo import DEFAULT_PARTICIPANTS, DEFAULT_PRESET, MAX_PARTICIPANTS, MIN_PARTICIPANTS
from server.demo.profiles import CONDITIONS
from server.settings import Settings
from study.errors import StudyError

if TYPE_CHECKING:
    from server.demo.demo_study import DemoStudy


def demo_study(
    preset: Annotated[str, typer.Option(help=f"Protocol preset: {', '.join(CONDITIONS)}.")] = DEFAULT_PRESET,
    participants: Annotated[
        int,
        typer.Option(
            help=f"Simulated participants, {MIN_PARTICIPANTS} to {MAX_PARTICIPANTS}: all finish but three"
            " (one withdrawn, one part way, one not started)."
        ),
    ] = DEFAULT_PARTICIPANTS,
    seed: Annotated[
        int | None,
        typer.Option(help="The study's seed: the same seed makes the same demo (default: at random)."),
    ] = None,
    name: Annotated[
        str | None,
        typer.Option(help="The study's name (default: \"Demo: \", the preset's title and the time)."),
    ] = None,
    workers: Annotated[
        int | None, typer.Option(help="Processes walking participants at once (default: one per core).")
    ] = None,
    base_url: Annotated[
        str | None,
        typer.Option(help="Where this server is reached (default: http://HOST:PORT of the settings)."),
    ] = None,
) -> None:
    """Make a demo study: simulated participants walked through the real flow, with
    plausible answers and synthesized trial logs; print where to look at it."""
    from server.demo.demo_study import make_demo_study
    from study.storage.database import make_engine, upgrade

    settings = Settings()
    try:
        upgrade(settings.database_url)
        engine = make_engine(settings.database_url)
        try:
            made = make_demo_study(
                engine,
                preset=preset,
                participants=participants,
                seed=seed,
                name=name,
                grace_s=settings.trial_reconnect_grace_s,
                workers=workers,
            )
        finally:
            engine.dispose()
    except StudyError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    _print(made, preset, (base_url or f"http://{settings.host}:{settings.port}").rstrip("/"))


def _print(made: DemoStudy, preset: str, base_url: str) -> None:
    typer.echo(f"demo study {made.study_id}: {made.name} (preset {preset}, seed {made.seed})")
    by_state: dict[str, list[str]] = {}
    for code, state in made.states.items():
        by_state.setdefault(state, []).append(code)
    typer.echo("; ".join(f"{state}: {', '.join(codes)}" for state, codes in by_state.items()))
    processes = f"{made.processes} process" + ("es" if made.processes > 1 else "")
    typer.echo(
        f"{made.trials} trials, {made.ticks} ticks stored in {made.seconds:.1f} s"
        f" ({made.cpu_s:.1f} s of CPU in {processes})"
    )
    typer.echo(
        f"see it at {base_url}/admin/studies/{made.study_id} (pointandgo serve; an experimenter's login)"
    )
