"""`pointandgo analyze --study ID --out DIR`: the files the analysis writes, read from
the study in the database of the settings; an unknown study refused in one line."""

from __future__ import annotations

import pandas as pd
from typer.testing import CliRunner

from server.cli import app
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
    assert table2.columns.tolist() == ["task", "system", "metric", "mean", "se", "n"]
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
