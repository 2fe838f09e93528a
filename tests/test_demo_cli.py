"""`pointandgo demo-study`: it says which study it made and where to look at it, and a
bad preset or count is one line that creates nothing."""

import re

import pytest
from sqlmodel import Session, select
from typer.testing import CliRunner

from server.cli import app
from server.demo.profiles import CONDITIONS
from study.storage.database import make_engine
from study.storage.tables import Study

runner = CliRunner()


def invoke(database_url, *args):
    return runner.invoke(app, ["demo-study", *args], env={"POINTANDGO_DATABASE_URL": database_url})


def studies(database_url) -> list[Study]:
    engine = make_engine(database_url)
    try:
        with Session(engine) as session:
            return list(session.exec(select(Study)))
    finally:
        engine.dispose()


def test_it_prints_the_study_its_seed_and_the_admin_page_to_open(database_url):
    result = invoke(
        database_url,
        "--preset",
        "paper-translation-study",
        "--participants",
        "4",
        "--seed",
        "3",
        "--base-url",
        "https://lab.example.org/",
    )
    assert result.exit_code == 0, result.output
    (study,) = studies(database_url)
    assert study.demo is True
    assert study.seed == 3
    first = result.stdout.splitlines()[0]
    assert re.fullmatch(
        rf"demo study {study.id}: {re.escape(study.name)} \(preset paper-translation-study, seed 3\)", first
    )
    assert "finished: P01; withdrawn: P02; part way: P03; not started: P04" in result.stdout
    assert f"https://lab.example.org/admin/studies/{study.id}" in result.stdout


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--participants", "3"], "participants: a whole number from 4"),
        (["--preset", "paper-user-studdy"], ", ".join(CONDITIONS)),
        (["--seed", "-5"], "seed: a whole number from 0"),
    ],
)
def test_a_bad_preset_or_count_is_one_line_and_creates_nothing(database_url, args, words):
    result = invoke(database_url, *args)
    assert result.exit_code == 2
    assert result.stdout == ""
    (line,) = result.stderr.splitlines()
    assert line.startswith("error: ")
    assert words in line
    assert studies(database_url) == []
