"""Table II's numbers (mean ± standard error per task and system), the abstract's
percent reductions, and Table I's (time and preference counts of the ablations)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from study.analysis.cells import Cells
from study.analysis.metrics import OVERALL, REFERENCE_SYSTEM
from study.analysis.options import CORRECTION_TITLES, DEFAULT_SE

TABLE2_COLUMNS = ["task", "system", "metric", "mean", "se", "n", "se_n"]
REDUCTION_COLUMNS = ["task", "metric", "system", "reference_mean", "system_mean", "reduction_pct"]


def per_task_and_overall(cells: Cells) -> pd.DataFrame:
    """participant, task, system, value: the cells, and per participant and system the
    mean over the tasks as task ``overall`` (every task weighs the same)."""
    values = cells.values[["participant", "task", "system", "value"]]
    overall = values.groupby(["participant", "system"], as_index=False)["value"].mean()
    overall.insert(1, "task", OVERALL)
    return pd.concat([values, overall], ignore_index=True)


def table2_rows(cells: Cells, se: str = DEFAULT_SE) -> pd.DataFrame:
    """Mean and n over participants, per task and system, and the standard error
    (sample SD / √se_n): over the participants' means (``se`` ``participants``,
    se_n = n), or over every counted trial or block of theirs pooled (``pooled``,
    se_n their number; overall: all of the system's, every task's)."""
    values = per_task_and_overall(cells)
    observations = cells.observations
    rows = []
    for task in (*cells.tasks, OVERALL):
        for system in cells.systems:
            sample = values.loc[(values["task"] == task) & (values["system"] == system), "value"]
            if sample.empty:
                continue
            spread = sample
            if se == "pooled":
                pooled = observations[observations["system"] == system]
                spread = pooled["value"] if task == OVERALL else pooled.loc[pooled["task"] == task, "value"]
            rows.append(
                (
                    task,
                    system,
                    cells.analysis,
                    sample.mean(),
                    standard_error(spread),
                    len(sample),
                    len(spread),
                )
            )
    return pd.DataFrame(rows, columns=TABLE2_COLUMNS)


def standard_error(sample: pd.Series) -> float:
    """The standard error of the mean (NaN for fewer than two values)."""
    n = len(sample)
    return float(sample.std(ddof=1)) / math.sqrt(n) if n > 1 else math.nan


def reductions(table2: pd.DataFrame, reference: str = REFERENCE_SYSTEM) -> pd.DataFrame:
    """How much lower the reference system's mean is than each other system's, in
    percent of the other's: 100 x (other - reference) / other (the abstract's "reduced
    completion times by 31 %": 76.8 s against 111.9 s); none against a mean of 0."""
    rows = []
    for (task, metric), group in table2.groupby(["task", "metric"], sort=False):
        means = dict(zip(group["system"], group["mean"], strict=True))
        if reference not in means:
            continue
        for system, mean in means.items():
            if system == reference:
                continue
            if mean == 0:
                continue  # nothing to reduce (the rotation study's mode switches)
            share = 100.0 * (mean - means[reference]) / mean
            rows.append((task, metric, system, means[reference], mean, share))
    return pd.DataFrame(rows, columns=REDUCTION_COLUMNS)


TABLE1_COLUMNS = ["task", "system", "time_mean_s", "time_se_s", "n", "preferred", "respondents", "p", "test"]


def table1_rows(
    time_table2: pd.DataFrame,
    posthoc: pd.DataFrame,
    rankings: pd.DataFrame,
    *,
    kind: str,
    systems: Sequence[str],
    allowed: set[str] | None,
    reference: str = REFERENCE_SYSTEM,
) -> pd.DataFrame:
    """Table I: per task and system the time (mean ± SE), how many chose the system
    first in the final ``kind`` (ranking or preference) of how many answered, and the
    post-hoc p value against the reference system (:func:`study.analysis.inference.posthoc`'s
    ``p``: the corrected paired t-test, or Wilcoxon's where normality fails)."""
    firsts, respondents = _first_choices(rankings, kind, allowed)
    rows = []
    time_rows = time_table2[time_table2["task"] != OVERALL]
    for task, group in time_rows.groupby("task", sort=False):
        for system in systems:
            row = group[group["system"] == system]
            mean, se, n = row.iloc[0][["mean", "se", "n"]] if not row.empty else (math.nan, math.nan, 0)
            p, test = _p_against(posthoc, str(task), reference, system)
            rows.append((task, system, mean, se, int(n), firsts.get(system, 0), respondents, p, test))
    return pd.DataFrame(rows, columns=TABLE1_COLUMNS)


def _first_choices(rankings: pd.DataFrame, kind: str, allowed: set[str] | None) -> tuple[dict[str, int], int]:
    """How many participants put each system first, and how many answered."""
    if rankings.empty or "kind" not in rankings:
        return {}, 0
    answers = rankings[rankings["kind"] == kind]
    if allowed is not None:
        answers = answers[answers["participant"].isin(allowed)]
    firsts = answers[answers["rank"] == 1].drop_duplicates("participant")
    return firsts["system"].value_counts().to_dict(), answers["participant"].nunique()


def _p_against(posthoc: pd.DataFrame, task: str, reference: str, system: str) -> tuple[float, str]:
    """The reported post-hoc p of ``system`` against the reference, and its test's name."""
    if system == reference or posthoc.empty:
        return math.nan, ""
    rows = posthoc[
        (posthoc["task"] == task)
        & (posthoc["metric"] == "completion_time_s")
        & (
            ((posthoc["a"] == reference) & (posthoc["b"] == system))
            | ((posthoc["a"] == system) & (posthoc["b"] == reference))
        )
    ]
    if rows.empty:
        return math.nan, ""
    row = rows.iloc[0]
    return float(row["p"]), f"{TEST_NAMES[row['test']]}, {CORRECTION_TITLES[row['correction']]}"


TEST_NAMES = {"paired t": "paired t-test", "wilcoxon": "Wilcoxon signed-rank test"}
