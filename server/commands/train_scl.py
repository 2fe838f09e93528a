"""`pointandgo train-scl --task NAME`: the SCL baseline's network trained on the task's
scripted demonstrations (docs/scl.md, "Training"). Needs the ``[train]`` extra (JAX,
optax); the app itself runs the weights it writes with numpy alone."""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from controllers.errors import ControllerError
from controllers.scl.model import TRAINED_TASKS, weights_path

if TYPE_CHECKING:
    from types import ModuleType

    from controllers.scl.training import Fitted, Recording

DEFAULT_EPISODES = 100
"""Demonstrations per task by default: those of the committed weights (docs/scl.md)."""
TRAIN_EXTRA = "pip install 'pointandgo[train]'"


class RefusedError(ValueError):
    """An option that is not valid: said before anything runs."""


def train_scl(
    task: Annotated[str, typer.Option(help=f"The task: {', '.join(TRAINED_TASKS)}.")],
    episodes: Annotated[
        int, typer.Option(help="Demonstrations to run (seeds 0 .. N-1), 2 or more; failed ones are left out.")
    ] = DEFAULT_EPISODES,
    epochs: Annotated[int, typer.Option(help="Passes over the training set, 1 or more.")] = 50,
    seed: Annotated[
        int, typer.Option(help="Seed of the weights' init, the held-out split and the shuffling.")
    ] = 0,
    out: Annotated[
        Path | None,
        typer.Option(help="The .npz file to write (default: the task's committed weights in the package)."),
    ] = None,
) -> None:
    """Train the SCL baseline's network for a task on its scripted demonstrations (with
    a progress bar), print the losses and how much of the held-out demonstrations'
    joint velocity the 2-D map reconstructs, and write the weights."""
    path = out if out is not None else weights_path(task)
    try:
        _check(task, episodes, epochs, seed, path)
        training = _training_module()
    except RefusedError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    try:
        fitted = _fit(training, task, episodes, epochs, seed)
    except ControllerError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    fitted.model.save(path)
    _print(fitted, path)


def _check(task: str, episodes: int, epochs: int, seed: int, path: Path) -> None:
    if task not in TRAINED_TASKS:
        raise RefusedError(f"unknown task {task!r}; SCL trains on: {', '.join(TRAINED_TASKS)}")
    if episodes < 2:
        raise RefusedError(f"--episodes must be 2 or more (training and held-out), got {episodes}")
    if epochs < 1:
        raise RefusedError(f"--epochs must be 1 or more, got {epochs}")
    if seed < 0:
        raise RefusedError(f"--seed must be 0 or more, got {seed}")
    if path.suffix != ".npz":
        raise RefusedError(f"--out must be an .npz file, got {path}")
    if not path.parent.is_dir():
        raise RefusedError(f"--out's folder {path.parent} does not exist")
    if not os.access(path.parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise RefusedError(f"cannot write {path}")


def _training_module() -> ModuleType:
    """The training module, whose JAX and optax are an optional extra."""
    try:
        return importlib.import_module("controllers.scl.training")
    except ModuleNotFoundError as error:
        if error.name is not None and error.name.split(".")[0] in ("jax", "jaxlib", "optax"):
            raise RefusedError(
                f"training needs JAX and optax ({error.name} is missing): {TRAIN_EXTRA}"
            ) from None
        raise


def _fit(training: ModuleType, task: str, episodes: int, epochs: int, seed: int) -> Fitted:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    failed = 0
    with Progress(*columns, console=Console(stderr=True)) as progress:
        demos = progress.add_task(f"{task} demonstrations", total=episodes)
        fits = progress.add_task("epochs", total=epochs, visible=False)

        def demonstrated(recording: Recording) -> None:
            nonlocal failed
            failed += not recording.success
            progress.update(demos, advance=1, description=f"{task} demonstrations ({failed} failed)")

        def epoch_done(epoch: int, train_loss: float, held_out_loss: float) -> None:
            description = f"epochs (loss {train_loss:.4f}, held out {held_out_loss:.4f} rad/s)"
            progress.update(fits, completed=epoch, visible=True, description=description)

        fitted: Fitted = training.fit(
            task, episodes=episodes, epochs=epochs, seed=seed, progress=demonstrated, on_epoch=epoch_done
        )
    return fitted


def _print(fitted: Fitted, path: Path) -> None:
    meta, scores = fitted.model.meta, fitted.held_out_reconstruction
    failed = meta["failed_seeds"]
    successful = meta["episodes"] - len(failed)
    which = f" (seeds {', '.join(map(str, failed))})" if failed else ""
    typer.echo(
        f"{fitted.model.task}: {meta['episodes']} demonstrations in {meta['demonstrations_s']:.0f} s,"
        f" {successful} successful, {len(failed)} failed{which}"
    )
    typer.echo(
        f"trained on {len(fitted.train_set.seeds)} demonstrations ({meta['train_samples']} ticks),"
        f" held out {len(fitted.held_out.seeds)} ({meta['held_out_samples']} ticks);"
        f" {meta['epochs']} epochs in {meta['training_s']:.0f} s"
    )
    typer.echo(
        f"loss, mean ||u - û||: training {meta['train_loss_rad_s']:.4f} rad/s,"
        f" held out {meta['held_out_loss_rad_s']:.4f} rad/s"
    )
    typer.echo(
        f"held-out reconstruction, mean 1 - ||u - û||/||u||: {scores.mean():.3f}"
        f" (per demonstration {scores.min():.3f} to {scores.max():.3f})"
    )
    typer.echo(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB, sha256 {fitted.model.digest[:12]})")
