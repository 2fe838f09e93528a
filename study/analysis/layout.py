"""The paper's table layouts, as grids that the Markdown files and the Results page
both render: Table II (rows: tasks and Overall; column groups: metric; columns:
system) and Table I (columns: systems; rows: time, preference, p value)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from study.analysis.metrics import ALPHA, METRICS, OVERALL, REFERENCE_SYSTEM, metric, system_title, task_title
from study.analysis.options import CORRECTION_TITLES, Options

SIGNIFICANCE_MARKS = {"cartesian": "bold", "scl": "underline"}
"""How a reference cell says it differs from a system (the pair's post-hoc p < alpha), as
in the paper's Table II: bold against Cartesian, underlined against SCL."""
MARK_WORDS = {"bold": "bold", "underline": "underlined"}
SE_FOOTNOTES = {
    "participants": (
        "mean ± standard error over participants (each participant's mean is one value; n = {ns})"
    ),
    "pooled": (
        "mean over participants (n = {ns}) ± standard error over {pooled} pooled as one observation "
        "(the reading that reproduces the paper's standard errors); the tests use the participants' means"
    ),
}
"""Per unit of the standard error, how Tables I and II say what their mean ± SE is
(``pooled``: what was pooled, every trial or also every block)."""


def se_sentence(se: str, ns: list[int], pooled: str = "every counted trial") -> str:
    """What a mean ± SE of the tables is, for the unit ``se`` and the participants'
    counts ``ns`` (one per cell; the distinct ones are listed)."""
    counts = ", ".join(map(str, sorted(set(ns)))) or "0"
    return SE_FOOTNOTES[se].format(ns=counts, pooled=pooled)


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


def table2_grid(
    table2: pd.DataFrame,
    posthoc: pd.DataFrame,
    *,
    options: Options | None = None,
    trials_used: pd.DataFrame | None = None,
    digits: int = 1,
) -> Grid:
    """Table II: mean ± SE per task and Overall (not for a single task) and metric x
    system, the reference system's cells marked where it differs significantly from
    Cartesian (bold) or SCL (underlined); the footnote says the standard error's unit
    and the correction of ``options``, and (from ``trials_used``) how many trials ended
    at the time limit."""
    options = options or Options()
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
    se_words = se_sentence(
        options.se, [int(n) for n in table2["n"]], pooled="every counted trial (the workload: every block)"
    )
    footnote = (
        f"{se_words[0].upper()}{se_words[1:]}. "
        f"{_marks_sentence(set(table2['system']), options.correction)}"
        f"{timeout_sentence(trials_used)}"
    )
    return Grid([(group, system_title(system)) for group, system in columns], rows, footnote)


def _marks_sentence(systems: set[str], correction: str) -> str:
    """What the marks of the reference's cells mean, naming only those that can occur:
    a mark against a system that is not in the table is never drawn ("" when none can)."""
    marked = [(system, mark) for system, mark in SIGNIFICANCE_MARKS.items() if system in systems]
    if REFERENCE_SYSTEM not in systems or not marked:
        return ""
    meanings = "; ".join(
        f"{MARK_WORDS[mark]}: {'significantly different ' if i == 0 else ''}from {system_title(system)}"
        for i, (system, mark) in enumerate(marked)
    )
    return (
        f"{system_title(REFERENCE_SYSTEM)} {meanings} "
        f"(post-hoc paired t-test, or Wilcoxon signed-rank where Shapiro-Wilk rejects normality; "
        f"{_correction_words(correction)}, p < {ALPHA}; the paper names no correction). "
    )


def _correction_words(correction: str) -> str:
    if correction == "none":
        return "uncorrected"
    return f"{CORRECTION_TITLES[correction]} over the pairs of a task and metric"


def timeout_sentence(trials_used: pd.DataFrame | None) -> str:
    """How many counted trials ended at the time limit, per task x system: "Trials that
    ended at the time limit (counted at it): Banana Pick and Place x Cart. 2."."""
    if trials_used is None or trials_used.empty:
        return "No trial ended at the time limit."
    ended = trials_used[trials_used["timeout"] > 0]
    if ended.empty:
        return "No trial ended at the time limit."
    counts = "; ".join(
        f"{task_title(str(row.task))} x {system_title(str(row.system))} {int(row.timeout)}"
        for row in ended.itertuples()
    )
    return (
        "Trials that ended at the time limit (outcome timeout, counted with the limit as their time): "
        f"{counts}."
    )


def _marks(posthoc: pd.DataFrame, task: str, metric: str) -> tuple[str, ...]:
    if posthoc.empty:
        return ()
    rows = posthoc[(posthoc["task"] == task) & (posthoc["metric"] == metric) & (posthoc["p"] < ALPHA)]
    # Only the reference's own pairs: a significant Cartesian-SCL difference says nothing of PnG.
    pairs = zip(rows["a"], rows["b"], strict=True)
    against = {b if a == REFERENCE_SYSTEM else a for a, b in pairs if REFERENCE_SYSTEM in (a, b)}
    return tuple(mark for system, mark in SIGNIFICANCE_MARKS.items() if system in against)


def table1_grid(
    table1: pd.DataFrame,
    *,
    options: Options | None = None,
    trials_used: pd.DataFrame | None = None,
    digits: int = 2,
) -> Grid:
    """Table I: per system the time (mean ± SE), the preference count, the p value
    against the reference system. The footnote says the standard error's unit of
    ``options`` (the time is Table II's) and, from ``trials_used``, how many trials
    ended at the time limit."""
    options = options or Options()
    columns = [(task_title(str(row.task)), system_title(str(row.system))) for row in table1.itertuples()]
    time = [Cell(mean_se(row.time_mean_s, row.time_se_s, digits)) for row in table1.itertuples()]
    preferred = [Cell(f"{row.preferred}/{row.respondents}") for row in table1.itertuples()]
    p = [Cell(p_text(row.p)) for row in table1.itertuples()]
    ns = [int(n) for n in table1["n"] if n > 0]  # 0: a system without data, shown as "-"
    footnote = (
        f"Time: each participant's mean recorded time; {se_sentence(options.se, ns)}. "
        f"{timeout_sentence(trials_used)} "
        "Pref.: participants who put the system first, of those who answered. "
        f"p: against {system_title(REFERENCE_SYSTEM)}, paired t-test (Wilcoxon signed-rank where "
        f"Shapiro-Wilk rejects normality), {CORRECTION_TITLES[options.correction]} over the pairs."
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
