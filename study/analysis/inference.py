"""The paper's tests, through pingouin: the two-way repeated-measures ANOVA (system x
task) with Mauchly's test, post-hoc paired t-tests between systems, Wilcoxon
signed-rank tests of the Likert items and of data that fail normality; the p values
of a family of pairs corrected for multiple comparisons as the analysis's options say
(:mod:`study.analysis.options`: Holm by default, Bonferroni, or none as the paper may
have done: it names no correction).

This project's, where the paper names no method: the Greenhouse-Geisser correction
where Mauchly's test rejects sphericity (the paper says only that sphericity "was
assessed"), and Shapiro-Wilk on the pairs' differences as the test of normality (the
paper: Wilcoxon "if normality was violated").

Every test takes one value per participant and cell (:mod:`study.analysis.cells`).
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Iterator
from typing import Any

import pandas as pd
import pingouin as pg
import scipy.stats

from study.analysis.cells import Cells
from study.analysis.metrics import ALPHA, MIN_PARTICIPANTS, OVERALL
from study.analysis.options import CORRECTIONS, DEFAULT_CORRECTION


def wilcoxon_method(differences: pd.Series) -> str:
    """scipy's exact null distribution when the paired differences are distinct and
    nonzero; else (ties, as Likert ratings always have, or zeros) the normal
    approximation with the tie correction and a continuity correction, as R's
    ``wilcox.test`` does with ties. (With ties and 13 pairs or fewer scipy 1.17 would
    run an exhaustive permutation test instead: 2 s a test here, 2 minutes for the 60
    Likert tests of a three-system study.)"""
    nonzero = differences[differences != 0]
    distinct = nonzero.abs().nunique() == len(nonzero)
    return "exact" if distinct and len(nonzero) == len(differences) else "asymptotic"


ANOVA_COLUMNS = [
    "metric", "source", "ddof1", "ddof2", "F", "p_unc", "mauchly_W", "mauchly_p", "sphericity",
    "eps_gg", "p_gg", "p", "corrected", "ng2", "n",
]  # fmt: skip
POSTHOC_COLUMNS = [
    "metric", "task", "a", "b", "mean_a", "mean_b", "t", "dof", "p_unc", "p_adjusted", "hedges",
    "shapiro_p", "wilcoxon_W", "wilcoxon_p", "wilcoxon_p_adjusted", "test", "p", "correction", "n",
]  # fmt: skip
WILCOXON_COLUMNS = [
    "task", "item", "a", "b", "median_a", "median_b", "W", "p_unc", "p_adjusted", "correction", "rbc", "n",
]  # fmt: skip


def anova(cells: Cells) -> tuple[pd.DataFrame, list[str]]:
    """The repeated-measures ANOVA of one metric over the factors with two levels or
    more (system and task; a one-task preset gives a one-way ANOVA over systems), and
    notes on what was not run or assumed.

    ``p`` is the Greenhouse-Geisser-corrected p value where Mauchly's test rejects
    sphericity (p < alpha), else the uncorrected one. A factor or interaction with one
    degree of freedom (two systems) is spherical by definition: W = 1, epsilon = 1."""
    factors = [name for name, levels in (("system", cells.systems), ("task", cells.tasks)) if len(levels) > 1]
    n = len(cells.participants)
    why_not = _untestable(cells, n, need_factor=bool(factors))
    if why_not:
        return pd.DataFrame(columns=ANOVA_COLUMNS), [f"{cells.analysis}: no ANOVA, {why_not}"]
    with warnings.catch_warnings():
        # pingouin 0.7 calls DataFrame.dropna(inplace=True), which pandas 3.1 deprecates.
        warnings.simplefilter("ignore", category=DeprecationWarning)
        table = pg.rm_anova(
            data=cells.values, dv="value", within=factors, subject="participant", correction=True
        )
    rows = [_anova_row(cells.analysis, row, n) for _, row in table.iterrows()]
    notes = [
        f"{row['source']} has two levels: sphericity holds by definition (epsilon = 1, no Mauchly's test)"
        for row in rows
        if row["source"] in ("system", "task") and row["ddof1"] == 1
    ]
    return pd.DataFrame(rows, columns=ANOVA_COLUMNS), notes


def _anova_row(metric: str, row: pd.Series, n: int) -> dict[str, Any]:
    """One source's line; pingouin leaves out the sphericity columns of a one-degree
    source (a two-level factor), whose W, epsilon and Mauchly p are 1."""
    one_df = int(row["ddof1"]) == 1
    p_unc = float(row["p_unc"])
    mauchly_p = 1.0 if one_df else float(row.get("p_spher", math.nan))
    violated = mauchly_p < ALPHA
    p_gg = p_unc if one_df else float(row.get("p_GG_corr", math.nan))
    return {
        "metric": metric,
        "source": str(row["Source"]),
        "ddof1": int(row["ddof1"]),
        "ddof2": int(row["ddof2"]),
        "F": float(row["F"]),
        "p_unc": p_unc,
        "mauchly_W": 1.0 if one_df else float(row.get("W_spher", math.nan)),
        "mauchly_p": mauchly_p,
        "sphericity": not violated,
        "eps_gg": 1.0 if one_df else float(row.get("eps", math.nan)),
        "p_gg": p_gg,
        "p": p_gg if violated else p_unc,
        "corrected": violated,
        "ng2": float(row["ng2"]),
        "n": n,
    }


def _untestable(cells: Cells, n: int, *, need_factor: bool) -> str | None:
    if n < MIN_PARTICIPANTS:
        return f"{n} participant{'s' if n != 1 else ''} with every cell (at least {MIN_PARTICIPANTS} needed)"
    if not need_factor:
        return "one system and one task: nothing to compare"
    if cells.values["value"].nunique() < 2:
        return "every value is the same"
    return None


def posthoc(cells: Cells, correction: str = DEFAULT_CORRECTION) -> pd.DataFrame:
    """Paired t-tests between every pair of systems, per task and overall (each
    participant's mean over the tasks); ``correction`` (Holm's by default) over the
    pairs of one metric and task (the paper's "effect of the control systems within
    each experiment").

    The paper used a Wilcoxon signed-rank test instead "if normality was violated":
    each pair also has the Shapiro-Wilk p of its differences and the Wilcoxon test
    (corrected over the same pairs); ``test`` names the one reported in ``p``,
    the t-test's unless Shapiro-Wilk rejects normality (p < alpha)."""
    if len(cells.participants) < MIN_PARTICIPANTS:
        return pd.DataFrame(columns=POSTHOC_COLUMNS)
    rows = []
    for task, wide in _wide_per_task(cells):
        family = [_paired_t(wide, a, b) for a, b in itertools.combinations(cells.systems, 2)]
        t_adjusted = _corrected([row["p_unc"] for row in family], correction)
        signed_adjusted = _corrected([row["wilcoxon_p"] for row in family], correction)
        for row, p_adjusted, wilcoxon_p_adjusted in zip(family, t_adjusted, signed_adjusted, strict=True):
            normal = not row["shapiro_p"] < ALPHA
            rows.append(
                {
                    "metric": cells.analysis,
                    "task": task,
                    **row,
                    "p_adjusted": p_adjusted,
                    "wilcoxon_p_adjusted": wilcoxon_p_adjusted,
                    "test": "paired t" if normal else "wilcoxon",
                    "p": p_adjusted if normal else wilcoxon_p_adjusted,
                    "correction": correction,
                    "n": len(wide),
                }
            )
    return pd.DataFrame(rows, columns=POSTHOC_COLUMNS)


def _paired_t(wide: pd.DataFrame, a: str, b: str) -> dict[str, Any]:
    row = {"a": a, "b": b, "mean_a": wide[a].mean(), "mean_b": wide[b].mean()}
    differences = wide[a] - wide[b]
    if differences.nunique() == 1:  # t is 0/0 or infinite, Shapiro-Wilk undefined
        same = bool(differences.iloc[0] == 0)
        return {
            **row,
            "t": math.nan,
            "dof": math.nan,
            "p_unc": 1.0 if same else 0.0,
            "hedges": math.nan,
            "shapiro_p": math.nan,
            **_signed_rank_of(wide[a], wide[b]),
        }
    test = pg.ttest(wide[a], wide[b], paired=True).iloc[0]
    hedges = float(pg.compute_effsize(wide[a], wide[b], paired=True, eftype="hedges"))
    # scipy's, not pingouin's normality(): that one refuses 3 participants.
    shapiro_p = float(scipy.stats.shapiro(differences.to_numpy()).pvalue)
    return {
        **row,
        "t": float(test["T"]),
        "dof": float(test["dof"]),
        "p_unc": float(test["p_val"]),
        "hedges": hedges,
        "shapiro_p": shapiro_p,
        **_signed_rank_of(wide[a], wide[b]),
    }


def _signed_rank_of(x: pd.Series, y: pd.Series) -> dict[str, float]:
    """The Wilcoxon signed-rank test of the pairs (W, p); p = 1 when every pair is equal."""
    if (x == y).all():
        return {"wilcoxon_W": math.nan, "wilcoxon_p": 1.0, "rbc": 0.0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)  # scipy on few nonzero pairs
        warnings.simplefilter("ignore", category=UserWarning)
        test = pg.wilcoxon(x, y, method=wilcoxon_method(x - y), correction=True).iloc[0]
    return {"wilcoxon_W": float(test["W_val"]), "wilcoxon_p": float(test["p_val"]), "rbc": float(test["RBC"])}


def wilcoxon(cells: Cells, correction: str = DEFAULT_CORRECTION) -> pd.DataFrame:
    """Wilcoxon signed-rank tests of each Likert item between every pair of systems,
    per task and overall, where a participant's overall rating is their mean over the
    tasks; ``correction`` over the pairs of one task and item. Pairs with equal
    ratings are dropped (scipy's default, Wilcoxon's own); the p value is that of
    :func:`wilcoxon_method`."""
    if len(cells.participants) < MIN_PARTICIPANTS:
        return pd.DataFrame(columns=WILCOXON_COLUMNS)
    values = cells.values
    overall = values.groupby(["participant", "system", "item"], as_index=False)["value"].mean()
    overall["task"] = OVERALL
    both = pd.concat([values, overall], ignore_index=True)
    rows = []
    for task in (*cells.tasks, OVERALL):
        for item in values["item"].unique():
            chosen = both[(both["task"] == task) & (both["item"] == item)]
            wide = chosen.pivot(index="participant", columns="system", values="value")
            family = [_signed_rank(wide, a, b) for a, b in itertools.combinations(cells.systems, 2)]
            adjusted = _corrected([row["p_unc"] for row in family], correction)
            shared = {"task": task, "item": item, "correction": correction, "n": len(wide)}
            for row, p_adjusted in zip(family, adjusted, strict=True):
                rows.append({**shared, **row, "p_adjusted": p_adjusted})
    return pd.DataFrame(rows, columns=WILCOXON_COLUMNS)


def _signed_rank(wide: pd.DataFrame, a: str, b: str) -> dict[str, Any]:
    test = _signed_rank_of(wide[a], wide[b])
    return {
        "a": a,
        "b": b,
        "median_a": wide[a].median(),
        "median_b": wide[b].median(),
        "W": test["wilcoxon_W"],
        "p_unc": test["wilcoxon_p"],
        "rbc": test["rbc"],
    }


def _wide_per_task(cells: Cells) -> Iterator[tuple[str, pd.DataFrame]]:
    """Per task and overall (with one task: the same): a row per participant, a column per system."""
    values = cells.values
    for task in cells.tasks:
        chosen = values[values["task"] == task]
        yield task, chosen.pivot(index="participant", columns="system", values="value")
    yield OVERALL, values.groupby(["participant", "system"])["value"].mean().unstack("system")


def _corrected(p_values: list[float], correction: str) -> list[float]:
    """The p values of one family corrected by ``correction`` (pingouin's multicomp)."""
    if not p_values:
        return []
    _, corrected = pg.multicomp(p_values, method=CORRECTIONS[correction])
    return [float(p) for p in corrected]
