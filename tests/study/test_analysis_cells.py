"""What counts and who is left out: the aggregation of repeated trials, timeouts,
attempts, complete cases, excluded and withdrawn participants, too little data."""

from __future__ import annotations

import pandas as pd
import pytest

from study.analysis import analyze, write
from study.analysis.metrics import OVERALL
from study.protocol.presets import Preset, load_preset
from tests.study.test_analysis_frames import make_frames

_USER_STUDY = load_preset("paper-user-study").protocol()
PRESET = Preset.from_protocol(
    _USER_STUDY | {"systems": [s for s in _USER_STUDY["systems"] if s["name"] != "scl"]}
)
"""The user study without SCL: png and cartesian."""


def table2_row(analysis, task, system, metric="completion_time_s"):
    table = analysis.table2
    rows = table[(table["task"] == task) & (table["system"] == system) & (table["metric"] == metric)]
    assert len(rows) == 1
    return rows.iloc[0]


def cell(frames, participant, task, system):
    trials = frames["trials"]
    return (trials["participant"] == participant) & (trials["task"] == task) & (trials["system"] == system)


def test_a_participant_missing_one_cell_is_left_out_of_that_metric_only():
    frames = make_frames(participants=6)
    trials = frames["trials"]
    frames["trials"] = trials[~(cell(frames, "P03", "cereal", "png") & (trials["kind"] == "recorded"))]
    analysis = analyze(frames, preset=PRESET)
    left = analysis.left_out
    trial_metrics = {"completion_time_s", "mode_switches", "pauses"}
    assert set(left["analysis"]) == trial_metrics
    assert set(left["participant"]) == {"P03"}
    assert left["reason"].str.contains("cereal x png").all()
    # Out of every task's row, the overall ones and the tests; still in the TLX's.
    assert set(analysis.table2.loc[analysis.table2["metric"].isin(trial_metrics), "n"]) == {5}
    assert set(analysis.table2.loc[analysis.table2["metric"] == "raw_tlx", "n"]) == {6}
    assert set(analysis.anova.loc[analysis.anova["metric"] == "completion_time_s", "n"]) == {5}
    assert set(analysis.posthoc.loc[analysis.posthoc["metric"] == "raw_tlx", "n"]) == {6}


def test_an_excluded_participant_is_left_out_of_everything_and_a_withdrawn_one_counts_when_complete():
    frames = make_frames(participants=6)
    people = frames["participants"]
    people.loc[people["participant"] == "P02", "status"] = "excluded"
    people.loc[people["participant"] == "P04", "status"] = "withdrawn"
    analysis = analyze(frames, preset=PRESET)
    left = analysis.left_out
    assert left.to_dict("records") == [
        {"participant": "P02", "analysis": "all", "reason": "excluded by the experimenter"}
    ]
    assert set(analysis.table2["n"]) == {5}
    assert set(analysis.wilcoxon["n"]) == {5}


def test_a_withdrawn_participant_who_stopped_part_way_is_left_out_with_their_status():
    frames = make_frames(participants=5)
    frames["participants"].loc[frames["participants"]["participant"] == "P05", "status"] = "withdrawn"
    trials = frames["trials"]
    frames["trials"] = trials[~((trials["participant"] == "P05") & (trials["task"] == "cabinet"))]
    analysis = analyze(frames, preset=PRESET)
    reasons = analysis.left_out.loc[analysis.left_out["analysis"] == "completion_time_s", "reason"]
    assert reasons.tolist() == ["withdrawn; no cabinet x cartesian, cabinet x png"]


def test_an_enrolled_participant_with_no_data_is_listed_as_left_out():
    frames = make_frames(participants=4)
    people = frames["participants"]
    frames["participants"] = pd.concat(
        [people, pd.DataFrame([{"participant": "P05", "status": "enrolled"}])], ignore_index=True
    )
    analysis = analyze(frames, preset=PRESET)
    left = analysis.left_out[analysis.left_out["participant"] == "P05"]
    assert set(left["analysis"]) == {"completion_time_s", "raw_tlx", "mode_switches", "pauses", "likert"}
    assert set(left["reason"]) == {"enrolled; no data yet"}


def test_a_timeout_counts_with_its_time_and_other_endings_do_not():
    frames = make_frames(participants=4)
    trials = frames["trials"]
    recorded = cell(frames, "P02", "banana", "png") & (trials["kind"] == "recorded")
    first, second = trials.index[recorded][:2]
    trials.loc[first, ["outcome", "completion_time_s"]] = ["timeout", 300.0]
    before = trials.loc[second, "completion_time_s"]
    trials.loc[second, "outcome"] = "invalidated"
    rerun = trials.loc[[second]].assign(attempt=2, outcome="success", completion_time_s=before + 10.0)
    abandoned = trials.loc[[second]].assign(attempt=3, outcome="abandoned", completion_time_s=1.0)
    frames["trials"] = pd.concat([trials, rerun, abandoned], ignore_index=True)
    analysis = analyze(frames, preset=PRESET)
    cells = analysis.cells["completion_time_s"].values
    value = cells[(cells["participant"] == "P02") & (cells["task"] == "banana") & (cells["system"] == "png")]
    assert value["value"].tolist() == [pytest.approx((300.0 + before + 10.0) / 2)]
    used = analysis.trials_used.set_index(["task", "system"]).loc[("banana", "png")]
    assert (used["timeout"], used["success"]) == (1, 4 * 2 - 1)
    assert used["not_counted"] == used["recorded"] - 8


def test_an_interrupted_attempt_is_not_counted(tmp_path):
    """P01's first trial of every block was interrupted after 1 s and run again."""
    frames = make_frames(participants=3)
    analysis = analyze(frames, preset=PRESET)
    cells = analysis.cells["completion_time_s"].values
    assert (cells.loc[cells["participant"] == "P01", "value"] > 10).all()


def test_too_little_data_gives_empty_tables_and_says_what_is_missing(tmp_path):
    frames = make_frames(participants=2)
    analysis = analyze(frames, preset=PRESET)
    assert not analysis.table2.empty  # the means of two participants are shown
    assert analysis.anova.empty
    assert analysis.posthoc.empty
    assert analysis.wilcoxon.empty
    assert "completion_time_s: no ANOVA, 2 participants with every cell (at least 3 needed)" in analysis.notes
    nothing = analyze({}, preset=PRESET)
    assert nothing.table2.empty
    assert not nothing.has_results
    written = {path.name for path in write(nothing, tmp_path)}
    assert {"table2.csv", "anova.csv", "posthoc.csv", "wilcoxon.csv", "left_out.csv", "table2.md"} <= written
    assert pd.read_csv(tmp_path / "table2.csv").columns.tolist() == [
        "task",
        "system",
        "metric",
        "mean",
        "se",
        "n",
        "se_n",
    ]


def test_a_task_nobody_has_reached_is_left_out_with_a_note():
    frames = make_frames(participants=4)
    for name in ("trials", "tlx", "likert"):
        frames[name] = frames[name][frames[name]["task"] != "cabinet"]
    analysis = analyze(frames, preset=PRESET)
    assert set(analysis.table2["task"]) == {"banana", "cereal", OVERALL}
    assert "completion_time_s: no data yet for task cabinet, left out" in analysis.notes
    assert analysis.left_out.empty


def test_a_participant_whose_data_were_deleted_is_left_out_of_everything():
    frames = make_frames(participants=5)
    people = frames["participants"]
    people["data_deleted_at"] = pd.Series([None] * len(people), dtype="datetime64[us, UTC]")
    people.loc[people["participant"] == "P03", ["status", "data_deleted_at"]] = [
        "withdrawn",
        pd.Timestamp("2026-12-16T10:00:00Z"),
    ]
    analysis = analyze(frames, preset=PRESET)  # P03's rows are still in the frames: they must not count
    assert analysis.left_out.to_dict("records") == [
        {"participant": "P03", "analysis": "all", "reason": "data deleted on request"}
    ]
    assert set(analysis.table2["n"]) == {4}
