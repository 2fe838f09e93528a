"""`pointandgo analyze --study ID --out DIR`: the files the analysis writes, read from
the study in the database of the settings; an unknown study refused in one line."""

from __future__ import annotations

import pandas as pd
from sqlmodel import Session
from typer.testing import CliRunner

from server.cli import app
from study.export import write_bundle, write_zip
from study.storage.database import make_engine
from tests.server.test_results import walked_study

runner = CliRunner()


def analyze_cli(database_url, *args):
    return runner.invoke(app, ["analyze", *args], env={"POINTANDGO_DATABASE_URL": database_url})


def test_analyze_writes_the_tables_and_figures_of_the_study(database_url, tmp_path):
    engine = make_engine(database_url)
    try:
        study_id = walked_study(engine, participants=4, finishing=3)
    finally:
        engine.dispose()
    out = tmp_path / "results"
    result = analyze_cli(database_url, "--study", str(study_id), "--out", str(out))
    assert result.exit_code == 0, result.output
    names = {path.name for path in out.iterdir()}
    assert {"table2.csv", "table2.md", "anova.csv", "posthoc.csv", "wilcoxon.csv", "reductions.csv",
            "left_out.csv", "table1.csv", "table1.md", "summary.md", "completion_time.png",
            "completion_time.svg", "likert_radar.png", "likert_radar.svg"} <= names  # fmt: skip
    table2 = pd.read_csv(out / "table2.csv")
    assert table2.columns.tolist() == ["task", "system", "metric", "mean", "se", "n", "se_n"]
    assert set(table2["n"]) == {3}
    left_out = pd.read_csv(out / "left_out.csv")
    assert set(left_out["participant"]) == {"P04"}
    assert "completion_time_s: 3 participants with every cell" in result.stdout
    assert "left out of at least one analysis: 1 participant (" in result.stdout
    assert f"study {study_id} analysed: {len(names)} files in {out}" in result.stdout


def test_an_unknown_study_is_refused_in_one_line(database_url, tmp_path):
    result = analyze_cli(database_url, "--study", "42", "--out", str(tmp_path / "none"))
    assert result.exit_code == 2
    assert result.stderr.strip().startswith("error: no study has id 42")
    assert not (tmp_path / "none").exists()


def test_an_export_bundle_folder_or_zip_gives_the_same_results_as_the_database(database_url, tmp_path):
    engine = make_engine(database_url)
    try:
        study_id = walked_study(engine, participants=4, finishing=3)
        with Session(engine) as session:
            write_bundle(session, study_id, tmp_path / "bundle")
            with (tmp_path / "bundle.zip").open("wb") as out:
                write_zip(session, study_id, out)
    finally:
        engine.dispose()
    tables = {}
    for source, args in (
        ("database", ["--study", str(study_id)]),
        ("folder", ["--bundle", str(tmp_path / "bundle")]),
        ("zip", ["--bundle", str(tmp_path / "bundle.zip")]),
    ):
        result = analyze_cli(database_url, *args, "--out", str(tmp_path / source))
        assert result.exit_code == 0, result.output
        tables[source] = pd.read_csv(tmp_path / source / "table2.csv")
    pd.testing.assert_frame_equal(tables["folder"], tables["database"])
    pd.testing.assert_frame_equal(tables["zip"], tables["database"])


def test_study_and_bundle_are_one_or_the_other(database_url, tmp_path):
    neither = analyze_cli(database_url, "--out", str(tmp_path / "a"))
    both = analyze_cli(database_url, "--study", "1", "--bundle", str(tmp_path), "--out", str(tmp_path / "b"))
    for result in (neither, both):
        assert result.exit_code == 2
        assert "give --study ID" in result.stderr
    not_a_bundle = analyze_cli(database_url, "--bundle", str(tmp_path), "--out", str(tmp_path / "c"))
    assert not_a_bundle.exit_code == 2
    assert "not a readable export bundle" in not_a_bundle.stderr
    assert not (tmp_path / "c").exists()


def test_the_correction_and_the_standard_errors_unit_are_options_of_the_command(database_url, tmp_path):
    engine = make_engine(database_url)
    try:
        study_id = walked_study(engine, participants=4, finishing=3)
    finally:
        engine.dispose()
    out = tmp_path / "results"
    result = analyze_cli(
        database_url, "--study", str(study_id), "--out", str(out), "--correction", "none", "--se", "pooled"
    )
    assert result.exit_code == 0, result.output
    assert set(pd.read_csv(out / "posthoc.csv")["correction"]) == {"none"}
    table2 = pd.read_csv(out / "table2.csv")
    # The short preset has one task and one recorded trial a block: as many trials as participants.
    assert (table2["se_n"] == table2["n"]).all()
    footnote = (out / "table2.md").read_text(encoding="utf-8")
    assert "uncorrected" in footnote
    assert "the paper names no correction" in footnote
    assert "pooled as one observation" in footnote


def test_an_unknown_correction_or_unit_is_refused_naming_the_valid_ones(database_url, tmp_path):
    for option, value, valid in (
        ("--correction", "sidak", "holm, bonferroni, none"),
        ("--se", "trials", "participants, pooled"),
    ):
        result = analyze_cli(database_url, "--study", "1", "--out", str(tmp_path / "x"), option, value)
        assert result.exit_code == 2
        assert result.stderr.strip() == f"error: {option[2:]} {value!r} is not one of {valid}"
        assert not (tmp_path / "x").exists()
