"""Whether this installation can run a preset, checked before a study is made of it.

``study`` may not import :mod:`controllers`, so a preset checks its system names only
against the names it is given (:meth:`Preset.usable`). What else a trial needs from
the controllers is checked here: every system of the preset in every scene its plan
runs it in (each task's scene, and the tutorial's practice scene when the preset has
a tutorial), so that weights SCL lacks are found when a study is created, not by a
participant halfway through it. A study keeps its preset (``Study.protocol``), and the
installation may lose a file after the study is made: the same check runs again on
each open study's stored preset when `serve` starts and when participants are added
(:func:`study_runnable`, :func:`check_open_studies`).
"""

from __future__ import annotations

from sqlmodel import Session, col, select

import controllers
from controllers.errors import ControllerError
from study.errors import PresetError
from study.protocol.flow import PRACTICE_SCENE
from study.protocol.presets import Preset
from study.storage.database import make_engine
from study.storage.tables import Study


def plan_scenes(preset: Preset) -> tuple[str, ...]:
    """Every scene a participant's plan of ``preset`` runs trials in, each once."""
    scenes = preset.task_names
    tutorial = preset.tutorial != "none"
    return (*scenes, PRACTICE_SCENE) if tutorial and PRACTICE_SCENE not in scenes else scenes


def runnable(preset: Preset) -> Preset:
    """``preset``, if every system it names exists and can run in every scene of its
    plan (``controllers.system_identity``: SCL loads its weights); else a PresetError
    that names each system and scene that cannot, and why."""
    preset.usable(controllers.SYSTEM_NAMES)
    failures: dict[str, list[str]] = {}
    for system in preset.system_names:
        for scene in plan_scenes(preset):
            try:
                controllers.system_identity(system, scene)
            except ControllerError as error:
                failures.setdefault(str(error), []).append(f"{system} in {scene}")
    if failures:
        reasons = "; ".join(f"{', '.join(where)}: {reason}" for reason, where in failures.items())
        raise PresetError(f"preset {preset.name!r} cannot run here: {reasons}")
    return preset


def study_runnable(study: Study) -> Preset:
    """The study's stored preset, if this installation can still run it (:func:`runnable`);
    else a PresetError that names the study, what is missing and the two ways on:
    make what is missing, or close the study."""
    try:
        return runnable(Preset.from_protocol(study.protocol))
    except PresetError as error:
        raise PresetError(
            f"study {study.id} ({study.name}): {error}. Restore what is missing, or close the study"
            f" (`pointandgo study close --study {study.id}`) if it is to run no more trials"
        ) from None


def check_open_studies(database_url: str) -> None:
    """Refuse (PresetError, one line per study) if an open study's stored preset cannot
    run here: `serve` calls it before it listens, so that no participant meets the
    missing file at a trial. A closed study runs no trial and is not checked."""
    engine = make_engine(database_url)
    problems = []
    try:
        with Session(engine) as session:
            query = select(Study).where(col(Study.closed_at).is_(None)).order_by(col(Study.id))
            for study in session.exec(query):
                try:
                    study_runnable(study)
                except PresetError as error:
                    problems.append(str(error))
    finally:
        engine.dispose()
    if problems:
        raise PresetError("\n".join(problems))
