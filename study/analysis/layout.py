"""The paper's table layouts, as grids that the Markdown files and the Results page
both render: Table II (rows: tasks and Overall; column groups: metric; columns:
system) and Table I (columns: systems; rows: time, preference, p value)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from study.analysis.metrics import ALPHA, METRICS, OVERALL, REFERENCE_SYSTEM, metric, system_title, task_title

SIGNIFICANCE_MARKS = {"cartesian": "bold", "scl": "underline"}
"""How a reference cell says it differs from a system (Holm p < alpha), as in the paper's
Table II: bold against Cartesian, underlined against SCL."""


@dataclass(frozen=True)
class Cell:
    text: str
    marks: tuple[str, ...] = ()
    """``bold`` and/or ``underline``."""


@dataclass(frozen=True)
class Grid:
    columns: list[tuple[str, str]]
    """(group, column) titles; group is "" for a table without groups."""
    rows: list[tuple[str, list[Cell]]]
    footnote: str


def mean_se(mean: float, se: float, digits: int) -> str:
    if math.isnan(mean):
        return "-"
    return f"{mean:.{digits}f} ± {se:.{digits}f}" if not math.isnan(se) else f"{mean:.{digits}f}"


def p_text(p: float) -> str:
    if math.isnan(p):
        return "-"
    return "p < 0.001" if p < 0.001 else f"{p:.3f}"


def table2_grid(table2: pd.DataFrame, posthoc: pd.DataFrame, digits: int = 1) -> Grid:
    """Table II: mean ± SE per task and Overall (not for a single task) and metric x
    system, the reference system's cells marked where it differs significantly from
    another system."""
    columns = [
        (metric.title, system)
        for metric in METRICS
        for system in table2.loc[table2["metric"] == metric.key, "system"].unique()
    ]
    tasks = [task for task in table2["task"].unique() if task != OVERALL]
    if len(tasks) != 1:
        tasks.append(OVERALL)  # with one task, Overall would repeat its row
    values = table2.set_index(["task", "metric", "system"])
    keys = {metric.title: metric.key for metric in METRICS}
    rows = []
    for task in tasks:
        cells = []
        for title, system in columns:
            key = (task, keys[title], system)
            if key not in values.index:
                cells.append(Cell("-"))
                continue
            row = values.loc[key]
            marks = _marks(posthoc, task, keys[title]) if system == REFERENCE_SYSTEM else ()
            cells.append(Cell(mean_se(float(row["mean"]), float(row["se"]), digits), marks))
        rows.append((task_title(task), cells))
    ns = sorted({int(n) for n in table2["n"]}) if not table2.empty else []
    footnote = (
        f"Mean ± standard error over participants (n = {', '.join(map(str, ns)) or 0}). "
        f"{system_title(REFERENCE_SYSTEM)} bold: significantly different from Cart.; underlined: from SCL "
        f"(post-hoc paired t-test, or Wilcoxon signed-rank where Shapiro-Wilk rejects normality; "
        f"Holm-corrected, p < {ALPHA})."
    )
    return Grid([(group, system_title(system)) for group, system in columns], rows, footnote)


def _marks(posthoc: pd.DataFrame, task: str, metric: str) -> tuple[str, ...]:
    if posthoc.empty:
        return ()
    rows = posthoc[(posthoc["task"] == task) & (posthoc["metric"] == metric) & (posthoc["p"] < ALPHA)]
    others = set(rows["a"]) | set(rows["b"])
    return tuple(mark for system, mark in SIGNIFICANCE_MARKS.items() if system in others)


def table1_grid(table1: pd.DataFrame, digits: int = 2) -> Grid:
    """Table I: per system the time (mean ± SE), the preference count, the p value
    against the reference system."""
    columns = [(task_title(str(row.task)), system_title(str(row.system))) for row in table1.itertuples()]
    time = [Cell(mean_se(row.time_mean_s, row.time_se_s, digits)) for row in table1.itertuples()]
    preferred = [Cell(f"{row.preferred}/{row.respondents}") for row in table1.itertuples()]
    p = [Cell(p_text(row.p)) for row in table1.itertuples()]
    footnote = (
        "Time: mean ± standard error over participants of each one's mean recorded time. "
        "Pref.: participants who put the system first, of those who answered. "
        f"p: against {system_title(REFERENCE_SYSTEM)}, paired t-test (Wilcoxon signed-rank where "
        "Shapiro-Wilk rejects normality), Holm-corrected over the pairs."
    )
    return Grid(columns, [("Time (s)", time), ("Pref.", preferred), ("p value", p)], footnote)


def markdown(grid: Grid, corner: str = "") -> str:
    """The grid as a GitHub Markdown table (bold as **…**, underline as <u>…</u>)."""
    header = [corner, *(f"{group} {column}".strip() for group, column in grid.columns)]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for title, cells in grid.rows:
        lines.append("| " + " | ".join([title, *(_marked(cell) for cell in cells)]) + " |")
    return "\n".join(lines) + f"\n\n{grid.footnote}\n"


def _marked(cell: Cell) -> str:
    text = cell.text
    if "underline" in cell.marks:
        text = f"<u>{text}</u>"
    if "bold" in cell.marks:
        text = f"**{text}**"
    return text


def reduction_sentences(reductions: pd.DataFrame) -> list[str]:
    """The abstract's sentences, from the overall rows: "PnG reduced completion times
    by 31 % against Cart. (76.8 against 111.9)"."""
    overall = reductions[reductions["task"] == OVERALL]
    return [
        f"{system_title(REFERENCE_SYSTEM)} {'reduced' if row.reduction_pct >= 0 else 'increased'} "
        f"{metric(str(row.metric)).noun} by {abs(row.reduction_pct):.0f} % against "
        f"{system_title(str(row.system))} ({row.reference_mean:.1f} against {row.system_mean:.1f})"
        for row in overall.itertuples()
    ]
