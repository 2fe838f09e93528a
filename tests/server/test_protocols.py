"""A preset is checked against this installation before a study is made of it
(server/protocols.py): every system in every scene its plan runs, so SCL weights that
are missing refuse `study create`, the admin's new study and `demo-study` clearly,
with nothing created, instead of failing a participant at the SCL block."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlmodel import Session, select
from typer.testing import CliRunner

from controllers.scl import model
from server.cli import app
from server.demo.demo_study import make_demo_study
from server.protocols import plan_scenes, runnable
from study.errors import PresetError
from study.protocol.flow import PRACTICE_SCENE, plan
from study.protocol.presets import PRESET_NAMES, Preset, load_preset
from study.storage.tables import Participant, Study
from tests.server.admin import admin_post

COMMITTED = model.WEIGHTS_DIR


def weights_only_of(monkeypatch: pytest.MonkeyPatch, folder: Path, tasks: tuple[str, ...]) -> Iterator[None]:
    """SCL's weights folder holds the committed files of ``tasks`` only, while it runs."""
    folder.mkdir()
    for task in tasks:
        shutil.copy(COMMITTED / f"{task}.npz", folder / f"{task}.npz")
    monkeypatch.setattr(model, "WEIGHTS_DIR", folder)
    model.load_task_model.cache_clear()
    yield
    model.load_task_model.cache_clear()


@pytest.fixture
def no_weights(monkeypatch, tmp_path) -> Iterator[None]:
    yield from weights_only_of(monkeypatch, tmp_path / "weights", ())


@pytest.fixture
def no_cereal_weights(monkeypatch, tmp_path) -> Iterator[None]:
    yield from weights_only_of(monkeypatch, tmp_path / "weights", ("banana", "cabinet"))


def with_changes(name: str, **changes) -> Preset:
    return Preset.from_protocol({**load_preset(name).protocol(), **changes})


def studies(engine) -> list[Study]:
    with Session(engine) as session:
        return list(session.exec(select(Study)).all())


# ---- the check ----


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_every_built_in_preset_runs_with_the_committed_weights(name):
    preset = load_preset(name)
    assert runnable(preset) is preset


@pytest.mark.parametrize("tutorial", ["first-time", "every-task", "none"])
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_the_scenes_checked_are_those_of_every_trial_of_a_plan(name, tutorial):
    preset = with_changes(name, tutorial=tutorial)
    steps = plan(preset, preset.system_names, preset.task_names)
    run = {step.task for step in steps if step.task is not None}
    assert set(plan_scenes(preset)) == run
    assert (PRACTICE_SCENE in run) is (tutorial != "none")


def test_missing_weights_name_every_file_and_where_the_plan_needs_it(no_weights):
    with pytest.raises(PresetError) as refused:
        runnable(load_preset("paper-user-study"))
    message = str(refused.value)
    for task in model.TRAINED_TASKS:
        assert str(model.weights_path(task)) in message
        assert f"`pointandgo train-scl --task {task}`" in message
        assert f"scl in {task}" in message
    assert f"scl in {PRACTICE_SCENE}" in message  # the tutorial runs the banana's weights
    assert "png in" not in message
    assert "cartesian in" not in message


def test_only_the_missing_file_is_named(no_cereal_weights):
    with pytest.raises(PresetError, match="cannot run here") as refused:
        runnable(load_preset("paper-user-study"))
    message = str(refused.value)
    assert "scl in cereal" in message
    assert str(model.weights_path("cereal")) in message
    for fine in ("banana", "cabinet", PRACTICE_SCENE):
        assert fine not in message


def test_a_preset_without_scl_needs_no_weights(no_weights):
    preset = load_preset("paper-rotation-study")
    assert "scl" not in preset.system_names
    assert runnable(preset) is preset


def test_scl_in_a_scene_without_trained_weights_is_refused():
    preset = with_changes("paper-user-study", tasks=[{"scene": "rotation"}], tutorial="none")
    with pytest.raises(PresetError, match="scl in rotation: scl runs with a task's trained weights"):
        runnable(preset)


def test_an_unknown_system_is_still_refused():
    preset = with_changes("paper-user-study", systems=[{"name": "png"}, {"name": "telepathy"}])
    with pytest.raises(PresetError, match="unknown system 'telepathy'"):
        runnable(preset)


# ---- where a study is made ----


def test_study_create_refuses_it_in_one_line_and_creates_nothing(no_cereal_weights, database_url, engine):
    result = CliRunner().invoke(
        app,
        ["study", "create", "--preset", "paper-user-study"],
        env={"POINTANDGO_DATABASE_URL": database_url},
    )
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith("error: preset 'paper-user-study' cannot run here: scl in cereal")
    assert "--task cereal" in result.stderr
    assert studies(engine) == []


def test_the_admins_new_study_refuses_it_next_to_the_form_and_creates_nothing(
    no_cereal_weights, admin_client, engine
):
    form = admin_client.get("/admin/studies/new")
    assert "This installation cannot run it: preset &#39;paper-user-study&#39; cannot run here" in form.text
    response = admin_post(admin_client, "/admin/studies", data={"preset": "paper-user-study"})
    assert response.status_code == 422
    assert "scl in cereal" in response.text
    assert "Nothing was created" in response.text
    assert studies(engine) == []


def test_a_demo_study_refuses_it_before_storing_anything(no_cereal_weights, engine):
    with pytest.raises(PresetError, match="scl in cereal"):
        make_demo_study(engine, preset="paper-user-study", workers=1)
    assert studies(engine) == []


# ---- after a study is made (issue 17: weights deleted since fail at the trial) ----


def participant_count(engine) -> int:
    with Session(engine) as session:
        return len(session.exec(select(Participant)).all())


@pytest.fixture
def user_study(database_url, engine, monkeypatch, tmp_path) -> Iterator[int]:
    """A user study made with the committed weights; then the cereal weights are gone."""
    made = CliRunner().invoke(
        app,
        ["study", "create", "--preset", "paper-user-study", "--participants", "2", "--json"],
        env={"POINTANDGO_DATABASE_URL": database_url},
    )
    assert made.exit_code == 0, made.output
    hidden = weights_only_of(monkeypatch, tmp_path / "weights", KEPT)
    next(hidden)
    yield json.loads(made.stdout)["study"]
    next(hidden, None)


KEPT = ("banana", "cabinet")
"""The weights left after the study is made: cereal's are gone."""


def serve(database_url: str, monkeypatch) -> tuple[object, list[object]]:
    """`pointandgo serve` on ``database_url``, with uvicorn replaced by a note that it would run."""
    import uvicorn

    started: list[object] = []
    monkeypatch.setattr(uvicorn, "run", lambda app, **options: started.append(app))
    result = CliRunner().invoke(app, ["serve"], env={"POINTANDGO_DATABASE_URL": database_url})
    return result, started


def test_serve_refuses_an_open_study_whose_weights_are_gone_in_one_message(
    user_study, database_url, monkeypatch
):
    result, started = serve(database_url, monkeypatch)
    assert result.exit_code == 2, result.output
    assert started == [], "the server did not start"
    (line,) = result.stderr.splitlines()[-1:]
    assert line.startswith(f"error: study {user_study} (Point and Go user study")
    assert "scl in cereal" in line
    assert str(model.weights_path("cereal")) in line
    assert "`pointandgo train-scl --task cereal`" in line
    assert f"`pointandgo study close --study {user_study}`" in line
    for kept in KEPT:
        assert f"scl in {kept}" not in line


def test_serve_starts_once_the_study_is_closed(user_study, database_url, monkeypatch):
    closed = CliRunner().invoke(
        app, ["study", "close", "--study", str(user_study)], env={"POINTANDGO_DATABASE_URL": database_url}
    )
    assert closed.exit_code == 0, closed.output
    result, started = serve(database_url, monkeypatch)
    assert result.exit_code == 0, result.output
    assert len(started) == 1


def test_study_enrol_refuses_a_study_whose_weights_are_gone_and_enrols_nobody(
    user_study, database_url, engine
):
    before = participant_count(engine)
    result = CliRunner().invoke(
        app, ["study", "enrol", "--study", str(user_study)], env={"POINTANDGO_DATABASE_URL": database_url}
    )
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(f"error: study {user_study} (Point and Go user study")
    assert "scl in cereal" in result.stderr
    assert "--task cereal" in result.stderr
    assert participant_count(engine) == before


def test_the_admins_add_participants_refuses_it_and_enrols_nobody(user_study, admin_client, engine):
    before = participant_count(engine)
    response = admin_post(admin_client, f"/api/admin/studies/{user_study}/participants", json={"count": 1})
    assert response.status_code == 422
    assert "scl in cereal" in response.json()["detail"]
    form = admin_post(admin_client, f"/admin/studies/{user_study}/participants", data={"count": "1"})
    assert "scl in cereal" in form.text
    assert participant_count(engine) == before
