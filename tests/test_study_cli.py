"""`pointandgo study create` and `study list` on both databases: the JSON's shape, links
made from the participants' tokens, real system orders (the experimenter's view),
and an unknown preset refused in one line."""

import itertools
import json

import pytest
from sqlmodel import Session, func, select
from typer.testing import CliRunner

from server.cli import app
from study.protocol.presets import PRESET_NAMES, load_preset
from study.storage.database import make_engine
from study.storage.tables import Participant, Study

runner = CliRunner()


@pytest.fixture
def invoke(database_url):
    def run(*args, **env):
        return runner.invoke(app, ["study", *args], env={"POINTANDGO_DATABASE_URL": database_url, **env})

    return run


def stored(database_url):
    engine = make_engine(database_url)
    try:
        with Session(engine) as session:
            return session.exec(select(Participant).order_by(Participant.id)).all()
    finally:
        engine.dispose()


def test_create_json_is_the_study_and_each_participants_code_link_and_order(invoke, database_url):
    result = invoke(
        "create", "--preset", "paper-rotation-study", "--participants", "3", "--json",
        "--base-url", "https://lab.example.org/study/",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    printed = json.loads(result.stdout)
    assert set(printed) == {"study", "participants"}
    assert isinstance(printed["study"], int)
    participants = stored(database_url)
    assert printed["participants"] == [
        {"code": p.code, "link": f"https://lab.example.org/study/p/{p.token}", "order": p.system_order}
        for p in participants
    ]
    assert [p["code"] for p in printed["participants"]] == ["P01", "P02", "P03"]
    assert all(set(p["order"]) == {"png", "png-vel", "cartesian"} for p in printed["participants"])


def test_by_default_one_participant_per_latin_square_order_and_links_to_this_server(invoke, database_url):
    result = invoke(
        "create", "--preset", "paper-user-study", "--json", POINTANDGO_HOST="10.0.0.5", POINTANDGO_PORT="9000"
    )
    assert result.exit_code == 0, result.output
    printed = json.loads(result.stdout)
    # three systems: a Williams square of 6 orders, each system in each place twice
    orders = [tuple(p["order"]) for p in printed["participants"]]
    assert sorted(orders) == sorted(itertools.permutations(("png", "cartesian", "scl")))
    assert all(p["link"].startswith("http://10.0.0.5:9000/p/") for p in printed["participants"])


def test_create_prints_codes_links_and_real_orders(invoke, database_url):
    result = invoke("create", "--preset", "paper-translation-study", "--participants", "2", "--name", "Pilot")
    assert result.exit_code == 0, result.output
    header, *lines = result.stdout.splitlines()
    assert "Pilot" in header
    assert "paper-translation-study" in header
    for line, participant in zip(lines, stored(database_url), strict=True):
        assert line.split("  ") == [
            participant.code,
            f"http://127.0.0.1:8000/p/{participant.token}",
            ", ".join(participant.system_order),
        ]


def test_an_unknown_preset_is_one_line_listing_the_presets_and_creates_nothing(invoke, database_url):
    result = invoke("create", "--preset", "paper-user-studdy")
    assert result.exit_code == 2
    assert result.stdout == ""
    (line,) = result.stderr.splitlines()
    assert all(name in line for name in PRESET_NAMES)
    engine = make_engine(database_url)
    with Session(engine) as session:
        assert session.exec(select(func.count()).select_from(Study)).one() == 0
    engine.dispose()


def test_list_shows_each_study_with_its_participants_by_status(invoke):
    assert (
        invoke(
            "create", "--preset", "paper-rotation-study", "--participants", "2", "--name", "First"
        ).exit_code
        == 0
    )
    assert (
        invoke("create", "--preset", "paper-user-study", "--participants", "0", "--name", "Second").exit_code
        == 0
    )
    listed = invoke("list")
    assert listed.exit_code == 0, listed.output
    first, second = listed.stdout.splitlines()
    version = load_preset("paper-rotation-study").version
    assert "First" in first
    assert f"paper-rotation-study {version}" in first
    assert "2 enrolled" in first
    assert "Second" in second
    assert "no participants" in second


def test_a_withdrawn_participants_slot_goes_to_the_one_enrolled_next(invoke, database_url):
    created = json.loads(
        invoke("create", "--preset", "paper-rotation-study", "--participants", "3", "--json").stdout
    )
    study, (_, second, _) = str(created["study"]), created["participants"]
    left = invoke("withdraw", "--study", study, "--code", "P02")
    assert left.exit_code == 0, left.output
    assert "P02" in left.stdout
    assert "slot 1" in left.stdout
    added = json.loads(invoke("enrol", "--study", study, "--participants", "2", "--json").stdout)
    assert added["study"] == created["study"]
    assert [p["code"] for p in added["participants"]] == ["P04", "P05"]
    assert added["participants"][0]["order"] == second["order"]
    by_code = {p.code: p for p in stored(database_url)}
    assert (by_code["P02"].status, by_code["P04"].slot, by_code["P05"].slot) == ("withdrawn", 1, 3)


def test_exclude_names_what_is_there_when_the_study_or_code_is_unknown(invoke, database_url):
    created = json.loads(
        invoke("create", "--preset", "paper-rotation-study", "--participants", "2", "--json").stdout
    )
    study = str(created["study"])
    unknown_study = invoke("exclude", "--study", "99", "--code", "P01")
    assert unknown_study.exit_code == 2
    assert f"the studies: {study}" in unknown_study.stderr
    unknown_code = invoke("exclude", "--study", study, "--code", "P7")
    assert unknown_code.exit_code == 2
    assert "P01, P02" in unknown_code.stderr
    assert invoke("exclude", "--study", study, "--code", "P01").exit_code == 0
    again = invoke("withdraw", "--study", study, "--code", "P01")
    assert again.exit_code == 2
    assert "already excluded" in again.stderr
    assert [p.status for p in stored(database_url)] == ["excluded", "enrolled"]


def test_participants_lists_every_link_again_with_its_status(invoke, database_url):
    created = json.loads(
        invoke("create", "--preset", "paper-rotation-study", "--participants", "3", "--json").stdout
    )
    study = str(created["study"])
    assert invoke("withdraw", "--study", study, "--code", "P02").exit_code == 0
    listed = invoke("participants", "--study", study, "--json")
    assert listed.exit_code == 0, listed.output
    shown = json.loads(listed.stdout)
    assert shown["study"] == created["study"]
    statuses = [p.pop("status") for p in shown["participants"]]
    assert shown["participants"] == created["participants"]
    assert statuses == ["enrolled", "withdrawn", "enrolled"]
    unknown = invoke("participants", "--study", "99")
    assert unknown.exit_code == 2
    assert f"the studies: {study}" in unknown.stderr
