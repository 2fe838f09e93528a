"""``analyze``: the export's frames of one study in, the paper's tables and tests out."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import pandas as pd

from study.analysis import descriptives, inference
from study.analysis.cells import Cells, likert_cells, metric_cells
from study.analysis.counting import COUNTED_KIND, LEFT_OUT_COLUMNS, counted_trials, eligible
from study.analysis.metrics import METRICS
from study.analysis.options import Options
from study.protocol.presets import Preset
from study.protocol.questionnaires import LIKERT_ITEMS

FRAMES = ("participants", "trials", "tlx", "likert", "rankings")
TRIALS_USED_COLUMNS = ["task", "system", "recorded", "success", "timeout", "not_counted"]


@dataclass(frozen=True)
class Analysis:
    """A study's results; every table a DataFrame with the columns of docs/analysis.md."""

    preset: Preset
    options: Options
    """The correction and the standard error's unit the tables were made with."""
    table2: pd.DataFrame
    """task, system, metric, mean, se, n, se_n (task ``overall``: over the tasks)."""
    reductions: pd.DataFrame
    anova: pd.DataFrame
    posthoc: pd.DataFrame
    wilcoxon: pd.DataFrame
    left_out: pd.DataFrame
    """participant, analysis, reason: who is not in an analysis, and why."""
    trials_used: pd.DataFrame
    """Per task and system: recorded trials, how they ended, how many were not counted."""
    table1: pd.DataFrame | None
    """The ablation layout (presets that end with a ranking or a preference), else None."""
    cells: dict[str, Cells] = field(repr=False)
    """What the tests ran on, per metric and ``likert`` (for the figures)."""
    notes: list[str]
    """What was left out of the analysis and why, in sentences."""

    @property
    def has_results(self) -> bool:
        return not self.table2.empty


def analyze(
    frames: Mapping[str, pd.DataFrame], *, preset: Preset, options: Options | None = None
) -> Analysis:
    """The paper's tables and tests from ``frames`` (``study.export.frames``: the
    keys of :data:`FRAMES`; a missing key counts as empty) for a study of ``preset``
    (the study's stored protocol: its systems and tasks), with ``options`` (the
    correction and the standard error's unit; default: Holm, over participants)."""
    options = options or Options()
    frames = {name: frames.get(name, pd.DataFrame()) for name in FRAMES}
    allowed, excluded = eligible(frames["participants"])
    statuses = _statuses(frames["participants"])
    tasks, systems = preset.task_names, preset.system_names
    cells = {
        metric.key: metric_cells(
            metric, frames, tasks=tasks, systems=systems, allowed=allowed, statuses=statuses
        )
        for metric in METRICS
        if metric.frame != "tlx" or "tlx" in preset.questionnaires_per_block
    }
    if "likert" in preset.questionnaires_per_block:
        items = [item.key for item in LIKERT_ITEMS]
        cells["likert"] = likert_cells(
            frames["likert"], items=items, tasks=tasks, systems=systems, allowed=allowed, statuses=statuses
        )
    notes = [note for cell in cells.values() for note in cell.notes]

    table2 = _concat(
        [descriptives.table2_rows(cell, options.se) for key, cell in cells.items() if key != "likert"],
        descriptives.TABLE2_COLUMNS,
    )
    anovas = []
    for key, cell in cells.items():
        if key == "likert":
            continue
        table, said = inference.anova(cell)
        anovas.append(table)
        notes.extend(said)
    posthoc = _concat(
        [inference.posthoc(cell, options.correction) for key, cell in cells.items() if key != "likert"],
        inference.POSTHOC_COLUMNS,
    )
    likert = cells.get("likert")
    wilcoxon = (
        inference.wilcoxon(likert, options.correction)
        if likert
        else pd.DataFrame(columns=inference.WILCOXON_COLUMNS)
    )
    table1 = None
    if preset.final is not None:
        time_rows = table2[table2["metric"] == "completion_time_s"]
        table1 = descriptives.table1_rows(
            time_rows,
            posthoc,
            frames["rankings"],
            kind=preset.final,
            systems=preset.system_names,
            allowed=allowed,
        )
    left_out = _concat([excluded, *(cell.left_out for cell in cells.values())], LEFT_OUT_COLUMNS)
    return Analysis(
        preset=preset,
        options=options,
        table2=table2,
        reductions=descriptives.reductions(table2),
        anova=_concat(anovas, inference.ANOVA_COLUMNS),
        posthoc=posthoc,
        wilcoxon=wilcoxon,
        left_out=left_out,
        trials_used=trials_used(frames["trials"], allowed),
        table1=table1,
        cells=cells,
        notes=list(dict.fromkeys(notes)),
    )


def trials_used(trials: pd.DataFrame, allowed: set[str] | None) -> pd.DataFrame:
    """Per task and system: the recorded trials of the analysed participants, how many
    ended in success and in timeout, and how many were not counted (interrupted,
    abandoned, invalidated, running, or an earlier attempt of a step)."""
    if trials.empty or "kind" not in trials:
        return pd.DataFrame(columns=TRIALS_USED_COLUMNS)
    recorded = trials[trials["kind"] == COUNTED_KIND]
    if allowed is not None:
        recorded = recorded[recorded["participant"].isin(allowed)]
    counted = counted_trials(recorded)
    rows = []
    for (task, system), group in recorded.groupby(["task", "system"], sort=False):
        used = counted[(counted["task"] == task) & (counted["system"] == system)]
        success = int((used["outcome"] == "success").sum())
        timeout = int((used["outcome"] == "timeout").sum())
        rows.append((task, system, len(group), success, timeout, len(group) - success - timeout))
    return pd.DataFrame(rows, columns=TRIALS_USED_COLUMNS)


def _statuses(participants: pd.DataFrame) -> dict[str, str]:
    if participants.empty or "status" not in participants:
        return {}
    return dict(zip(participants["participant"].astype(str), participants["status"].astype(str), strict=True))


def _concat(tables: list[pd.DataFrame], columns: list[str]) -> pd.DataFrame:
    tables = [table for table in tables if not table.empty]
    if not tables:
        return pd.DataFrame(columns=columns)
    return pd.concat(tables, ignore_index=True)[columns]
