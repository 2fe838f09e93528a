"""The analysis against independent computations on the same data: statsmodels'
AnovaRM (uncorrected F and p), scipy (paired t-tests, Wilcoxon signed-rank, the F
distribution) and the textbook definitions of the Greenhouse-Geisser epsilon and
Mauchly's W (from the covariance of orthonormal contrasts); Table II's means and
standard errors against numpy on the raw trials; a generated study whose structure
is known (a system effect put in is found, the reductions come out near those put in)."""

from __future__ import annotations

import gc
import math

import numpy as np
import pandas as pd
import pytest
import scipy.stats
from statsmodels.stats.anova import AnovaRM
from statsmodels.stats.multitest import multipletests

from study.analysis import analyze, inference
from study.analysis.analysis import FRAMES
from study.analysis.cells import metric_cells
from study.analysis.metrics import METRICS, OVERALL
from study.analysis.options import AnalysisOptionError, Options
from study.protocol.presets import Preset, load_preset
from study.protocol.questionnaires import LIKERT_ITEMS
from tests.study.test_analysis_frames import make_frames


@pytest.fixture(autouse=True, scope="module")
def _holm_without_a_full_collection():
    """statsmodels' Holm runs the garbage collector on every call (gc.collect() in
    multipletests), a quarter of a second each in a test process with this much on its
    heap: the module's 50-odd calls took 13 s of the reference computation. Within this
    module a collection asked for is skipped; the p values are the same."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(gc, "collect", lambda generation=2: 0)
        yield


USER_STUDY = load_preset("paper-user-study")
"""With SCL: three systems, so sphericity is a question for the system factor too."""
TWO_SYSTEMS = Preset.from_protocol(
    USER_STUDY.protocol() | {"systems": [s for s in USER_STUDY.protocol()["systems"] if s["name"] != "scl"]}
)
"""The user study without SCL: png and cartesian, whose system factor is spherical."""
TASKS = USER_STUDY.task_names


@pytest.fixture(scope="module")
def three():
    frames = make_frames(systems=("png", "cartesian", "scl"), participants=12, seed=1)
    return frames, analyze(frames, preset=USER_STUDY)


@pytest.fixture(scope="module")
def two():
    frames = make_frames(systems=("png", "cartesian"), participants=12, seed=2)
    return frames, analyze(frames, preset=TWO_SYSTEMS)


def cell_means(trials: pd.DataFrame, column: str) -> pd.DataFrame:
    """participant, task, system, value by plain numpy: the mean of each participant's
    successful recorded trials per task and system."""
    done = trials[(trials["kind"] == "recorded") & (trials["outcome"] == "success")]
    rows = []
    for key in sorted(set(zip(done["participant"], done["task"], done["system"], strict=True))):
        mask = (done["participant"] == key[0]) & (done["task"] == key[1]) & (done["system"] == key[2])
        rows.append((*key, float(np.mean(done.loc[mask, column].to_numpy(dtype=float)))))
    return pd.DataFrame(rows, columns=["participant", "task", "system", "value"])


def orthonormal_contrasts(k: int) -> np.ndarray:
    """(k, k-1): columns orthonormal and orthogonal to the constant."""
    helmert = np.zeros((k, k - 1))
    for j in range(1, k):
        helmert[:j, j - 1] = 1.0
        helmert[j, j - 1] = -float(j)
        helmert[:, j - 1] /= np.linalg.norm(helmert[:, j - 1])
    return helmert


def textbook_sphericity(wide: np.ndarray, contrasts: np.ndarray) -> tuple[float, float]:
    """Greenhouse-Geisser epsilon and Mauchly's W from the covariance of the transformed
    scores (n participants x k levels): eps = tr(S)^2 / (p tr(S^2)), W = det(S) / (tr(S)/p)^p."""
    covariance = np.cov(wide @ contrasts, rowvar=False)
    p = contrasts.shape[1]
    eps = np.trace(covariance) ** 2 / (p * np.trace(covariance @ covariance))
    w = np.linalg.det(covariance) / (np.trace(covariance) / p) ** p
    return float(eps), float(w)


def anova_row(analysis, metric: str, source: str) -> pd.Series:
    rows = analysis.anova[(analysis.anova["metric"] == metric) & (analysis.anova["source"] == source)]
    assert len(rows) == 1
    return rows.iloc[0]


# The ANOVA against statsmodels and the textbook


@pytest.mark.parametrize("metric", ["completion_time_s", "pauses"])
@pytest.mark.parametrize("design", ["three", "two"])
def test_the_anova_agrees_with_statsmodels_anovarm(metric, design, request):
    frames, analysis = request.getfixturevalue(design)
    data = cell_means(frames["trials"], metric)
    if metric == "pauses":
        data = data[data["system"] != "scl"]  # the paper counts no pauses for SCL
    fit = AnovaRM(data, depvar="value", subject="participant", within=["system", "task"]).fit()
    table = fit.anova_table
    for source, theirs in (("system", "system"), ("task", "task"), ("system * task", "system:task")):
        ours = anova_row(analysis, metric, source)
        assert ours["F"] == pytest.approx(table.loc[theirs, "F Value"], rel=1e-9)
        assert ours["p_unc"] == pytest.approx(table.loc[theirs, "Pr > F"], rel=1e-6)
        assert (ours["ddof1"], ours["ddof2"]) == (table.loc[theirs, "Num DF"], table.loc[theirs, "Den DF"])


def test_greenhouse_geisser_and_mauchly_of_three_systems_follow_the_textbook(three):
    frames, analysis = three
    data = cell_means(frames["trials"], "completion_time_s")
    # The system factor: each participant's mean over the tasks, per system.
    per_system = data.groupby(["participant", "system"])["value"].mean().unstack("system")
    eps, w = textbook_sphericity(per_system[["png", "cartesian", "scl"]].to_numpy(), orthonormal_contrasts(3))
    ours = anova_row(analysis, "completion_time_s", "system")
    assert ours["eps_gg"] == pytest.approx(eps, rel=1e-9)
    assert ours["mauchly_W"] == pytest.approx(w, rel=1e-9)
    # The corrected p: F on epsilon-scaled degrees of freedom.
    p_gg = scipy.stats.f.sf(ours["F"], eps * ours["ddof1"], eps * ours["ddof2"])
    assert ours["p_gg"] == pytest.approx(p_gg, rel=1e-6)
    # The interaction: the Kronecker product of the two factors' contrasts.
    wide = data.pivot(index="participant", columns=["system", "task"], values="value")
    wide = wide[[(s, t) for s in ("png", "cartesian", "scl") for t in TASKS]]
    contrasts = np.kron(orthonormal_contrasts(3), orthonormal_contrasts(3))
    eps, w = textbook_sphericity(wide.to_numpy(), contrasts)
    ours = anova_row(analysis, "completion_time_s", "system * task")
    assert ours["eps_gg"] == pytest.approx(eps, rel=1e-9)
    assert ours["mauchly_W"] == pytest.approx(w, rel=1e-9)


def test_the_reported_p_is_corrected_exactly_where_mauchly_rejects_sphericity(three):
    _, analysis = three
    for row in analysis.anova.itertuples():
        assert row.corrected == (row.mauchly_p < 0.05)
        assert row.p == (row.p_gg if row.corrected else row.p_unc)
        assert row.sphericity == (not row.corrected)


def test_with_two_systems_the_system_factor_is_spherical_by_definition(two):
    _, analysis = two
    row = anova_row(analysis, "completion_time_s", "system")
    assert row["ddof1"] == 1
    assert (row["mauchly_W"], row["mauchly_p"], row["eps_gg"]) == (1.0, 1.0, 1.0)
    assert row["p"] == row["p_unc"] == row["p_gg"]
    assert any("system has two levels" in note for note in analysis.notes)


# Post-hoc and Wilcoxon against scipy


@pytest.mark.parametrize("design", ["three", "two"])
def test_the_posthoc_tests_are_scipys_paired_t_tests_with_holms_correction(design, request):
    frames, analysis = request.getfixturevalue(design)
    data = cell_means(frames["trials"], "completion_time_s")
    for task in (*TASKS, OVERALL):
        chosen = data if task == OVERALL else data[data["task"] == task]
        wide = chosen.groupby(["participant", "system"])["value"].mean().unstack("system")
        ours = analysis.posthoc[
            (analysis.posthoc["metric"] == "completion_time_s") & (analysis.posthoc["task"] == task)
        ]
        assert len(ours) == math.comb(wide.shape[1], 2)
        expected = [scipy.stats.ttest_rel(wide[row.a], wide[row.b]) for row in ours.itertuples()]
        assert ours["t"].to_numpy() == pytest.approx([test.statistic for test in expected], rel=1e-9)
        assert ours["p_unc"].to_numpy() == pytest.approx([test.pvalue for test in expected], rel=1e-6)
        holm = multipletests([test.pvalue for test in expected], method="holm")[1]
        assert ours["p_adjusted"].to_numpy() == pytest.approx(holm, rel=1e-6)
        assert set(ours["correction"]) == {"holm"}, "Holm is the default"


@pytest.mark.parametrize("design", ["three", "two"])
def test_where_shapiro_wilk_rejects_normality_the_posthoc_reports_scipys_wilcoxon(design, request):
    """The paper: "A Wilcoxon signed-rank test was used ... if normality was violated"."""
    frames, analysis = request.getfixturevalue(design)
    kinds = set()
    for metric in ("completion_time_s", "mode_switches", "pauses"):
        data = cell_means(frames["trials"], metric)
        for task in (*TASKS, OVERALL):
            chosen = data if task == OVERALL else data[data["task"] == task]
            wide = chosen.groupby(["participant", "system"])["value"].mean().unstack("system")
            ours = analysis.posthoc[
                (analysis.posthoc["metric"] == metric) & (analysis.posthoc["task"] == task)
            ]
            signed = []
            for row in ours.itertuples():
                differences = wide[row.a] - wide[row.b]
                assert row.shapiro_p == pytest.approx(scipy.stats.shapiro(differences).pvalue, rel=1e-9)
                ties = differences.abs().nunique() < len(differences) or (differences == 0).any()
                test = scipy.stats.wilcoxon(
                    wide[row.a], wide[row.b], method="asymptotic" if ties else "exact", correction=True
                )
                assert row.wilcoxon_p == pytest.approx(test.pvalue, rel=1e-9)
                signed.append(test.pvalue)
                normal = row.shapiro_p >= 0.05
                assert row.test == ("paired t" if normal else "wilcoxon")
                kinds.add(row.test)
            holm = multipletests(signed, method="holm")[1]
            assert ours["wilcoxon_p_adjusted"].to_numpy() == pytest.approx(holm, rel=1e-6)
            expected = np.where(ours["test"] == "paired t", ours["p_adjusted"], ours["wilcoxon_p_adjusted"])
            assert ours["p"].to_numpy() == pytest.approx(expected)
    assert "paired t" in kinds


def test_the_likert_tests_are_scipys_wilcoxon_signed_rank_tests(three):
    frames, analysis = three
    likert = frames["likert"]
    checked = 0
    for row in analysis.wilcoxon.itertuples():
        chosen = likert[likert["item"] == row.item]
        if row.task != OVERALL:
            chosen = chosen[chosen["task"] == row.task]
        wide = chosen.groupby(["participant", "system"])["rating"].mean().unstack("system")
        if (wide[row.a] == wide[row.b]).all():
            continue
        expected = scipy.stats.wilcoxon(wide[row.a], wide[row.b], method="asymptotic", correction=True)
        assert pytest.approx(expected.statistic) == row.W
        assert row.p_unc == pytest.approx(expected.pvalue, rel=1e-9)
        assert row.median_a == np.median(wide[row.a])
        checked += 1
    items, pairs, tasks = len(LIKERT_ITEMS), 3, len(TASKS) + 1
    assert len(analysis.wilcoxon) == items * pairs * tasks
    assert checked > 0.9 * len(analysis.wilcoxon)


# Table II and the reductions


@pytest.mark.parametrize("metric", ["completion_time_s", "mode_switches", "pauses"])
def test_table2_means_and_standard_errors_agree_with_numpy(metric, three):
    frames, analysis = three
    data = cell_means(frames["trials"], metric)
    for (task, system), group in data.groupby(["task", "system"]):
        if system == "scl" and metric != "completion_time_s":
            continue
        _check_row(analysis.table2, task, system, metric, group["value"].to_numpy())
    overall = data.groupby(["participant", "system"])["value"].mean()
    for system, values in overall.groupby("system"):
        if system == "scl" and metric != "completion_time_s":
            continue
        _check_row(analysis.table2, OVERALL, system, metric, values.to_numpy())


def test_table2_workload_is_the_raw_tlx_per_block(three):
    frames, analysis = three
    tlx = frames["tlx"]
    subscales = tlx[["mental", "physical", "temporal", "performance", "effort", "frustration"]]
    tlx = tlx.assign(raw=subscales.to_numpy().mean(axis=1))
    for (task, system), group in tlx.groupby(["task", "system"]):
        _check_row(analysis.table2, task, system, "raw_tlx", group["raw"].to_numpy())


def _check_row(table2, task, system, metric, values):
    rows = table2[(table2["task"] == task) & (table2["system"] == system) & (table2["metric"] == metric)]
    assert len(rows) == 1, (task, system, metric)
    row = rows.iloc[0]
    assert row["n"] == row["se_n"] == len(values)
    assert row["mean"] == pytest.approx(np.mean(values), rel=1e-12)
    assert row["se"] == pytest.approx(np.std(values, ddof=1) / np.sqrt(len(values)), rel=1e-12)


def test_table2_has_the_columns_and_rows_of_the_paper_layout(three):
    _, analysis = three
    table2 = analysis.table2
    assert list(table2.columns) == ["task", "system", "metric", "mean", "se", "n", "se_n"]
    assert set(table2["task"]) == {*TASKS, OVERALL}
    # Mode switches and pauses are not reported for SCL (the paper: it has no modes).
    for metric in ("mode_switches", "pauses"):
        assert set(table2.loc[table2["metric"] == metric, "system"]) == {"png", "cartesian"}
    assert len(table2) == 4 * (3 + 3 + 2 + 2)


def test_a_system_effect_put_in_is_found_and_the_reductions_come_out_near_it():
    frames = make_frames(systems=("png", "cartesian"), participants=24, seed=3)
    analysis = analyze(frames, preset=TWO_SYSTEMS)
    assert anova_row(analysis, "completion_time_s", "system")["p"] < 0.001
    overall = analysis.reductions[analysis.reductions["task"] == OVERALL].set_index("metric")
    # Put in: PnG's time 0.69 of Cartesian's, mode switches 0.67, pauses 0.59 (the abstract's 31, 33, 41 %).
    assert overall.loc["completion_time_s", "reduction_pct"] == pytest.approx(31, abs=4)
    assert overall.loc["mode_switches", "reduction_pct"] == pytest.approx(33, abs=4)
    assert overall.loc["pauses", "reduction_pct"] == pytest.approx(41, abs=4)


def test_no_system_effect_put_in_is_rarely_found():
    """Under the null (every system as fast), the system effect is significant about
    5 % of the time: in 20 generated studies at most 4 times (P(X > 4) < 2 % for Bin(20, 0.05))."""
    same = {"png": 1.0, "cartesian": 1.0}
    time = next(metric for metric in METRICS if metric.key == "completion_time_s")
    found = 0
    for seed in range(20):  # the analysis's own cells and ANOVA, without the rest of it
        frames = make_frames(systems=("png", "cartesian"), participants=8, seed=100 + seed, time_factor=same)
        frames = {name: frames.get(name, pd.DataFrame()) for name in FRAMES}
        cells = metric_cells(
            time, frames, tasks=TASKS, systems=("png", "cartesian"), allowed=None, statuses={}
        )
        table, _ = inference.anova(cells)
        found += bool(table.set_index("source").loc["system", "p"] < 0.05)
    assert found <= 4


def test_a_reduction_is_the_share_of_the_other_systems_mean(two):
    _, analysis = two
    means = analysis.table2.set_index(["task", "metric", "system"])["mean"]
    for row in analysis.reductions.itertuples():
        reference = means[(row.task, row.metric, "png")]
        other = means[(row.task, row.metric, row.system)]
        assert row.reduction_pct == pytest.approx(100 * (1 - reference / other))


# The analysis's options: the correction and the standard error's unit

STATSMODELS_METHODS = {"holm": "holm", "bonferroni": "bonferroni"}


@pytest.mark.parametrize("correction", ["holm", "bonferroni", "none"])
def test_the_correction_of_every_family_is_the_one_asked_for(correction, three):
    """statsmodels' multipletests on each family's uncorrected p values (none: as they are)."""
    frames, _ = three
    analysis = analyze(frames, preset=USER_STUDY, options=Options(correction=correction))

    def adjusted(p_values):
        if correction == "none":
            return np.asarray(p_values)
        return multipletests(p_values, method=STATSMODELS_METHODS[correction])[1]

    for _, family in analysis.posthoc.groupby(["metric", "task"]):
        assert family["p_adjusted"].to_numpy() == pytest.approx(adjusted(family["p_unc"]), rel=1e-9)
        assert family["wilcoxon_p_adjusted"].to_numpy() == pytest.approx(
            adjusted(family["wilcoxon_p"]), rel=1e-9
        )
        reported = np.where(family["test"] == "paired t", family["p_adjusted"], family["wilcoxon_p_adjusted"])
        assert family["p"].to_numpy() == pytest.approx(reported)
    for _, family in analysis.wilcoxon.groupby(["task", "item"]):
        assert family["p_adjusted"].to_numpy() == pytest.approx(adjusted(family["p_unc"]), rel=1e-9)
    assert set(analysis.posthoc["correction"]) == set(analysis.wilcoxon["correction"]) == {correction}


def test_bonferroni_is_never_below_holm_and_holm_never_below_none(three):
    frames, _ = three
    p = {
        correction: analyze(frames, preset=USER_STUDY, options=Options(correction=correction)).posthoc[
            "p_adjusted"
        ]
        for correction in ("none", "holm", "bonferroni")
    }
    assert (p["none"] <= p["holm"] + 1e-12).all()
    assert (p["holm"] <= p["bonferroni"] + 1e-12).all()
    assert (p["none"] < p["bonferroni"]).any(), "three pairs: the correction changes something"


def test_the_pooled_standard_error_is_over_every_trial_or_block(three):
    """The paper's unit: every counted trial (the workload: every block) one observation,
    SE = SD / sqrt(their number), per task and system and, overall, over all the system's
    trials; the means stay the participants'."""
    frames, by_participant = three
    analysis = analyze(frames, preset=USER_STUDY, options=Options(se="pooled"))
    trials = frames["trials"]
    counted = trials[(trials["kind"] == "recorded") & (trials["outcome"] == "success")]
    tlx = frames["tlx"]
    subscales = tlx[["mental", "physical", "temporal", "performance", "effort", "frustration"]]
    blocks = tlx.assign(raw_tlx=subscales.to_numpy().mean(axis=1))
    pooled = analysis.table2.set_index(["task", "system", "metric"])
    for metric, source in (("completion_time_s", counted), ("pauses", counted), ("raw_tlx", blocks)):
        for system in ("png", "cartesian"):
            for task in (*TASKS, OVERALL):
                chosen = source[source["system"] == system]
                if task != OVERALL:
                    chosen = chosen[chosen["task"] == task]
                values = chosen[metric].to_numpy(dtype=float)
                row = pooled.loc[(task, system, metric)]
                assert row["se"] == pytest.approx(np.std(values, ddof=1) / np.sqrt(len(values)), rel=1e-12)
                assert row["se_n"] == len(values)
    same = ["task", "system", "metric", "mean", "n"]
    pd.testing.assert_frame_equal(analysis.table2[same], by_participant.table2[same])


@pytest.mark.parametrize(("field", "value"), [("correction", "sidak"), ("se", "trials")])
def test_an_unknown_option_is_refused_naming_the_valid_ones(field, value):
    with pytest.raises(AnalysisOptionError, match="is not one of"):
        Options(**{field: value})
