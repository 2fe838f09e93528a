"""The files: CSVs with their columns, the Markdown tables in the paper's layouts,
Table I of the ablation presets, the figures as valid PNG and SVG."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import pandas as pd
import pytest

from study.analysis import analyze, write
from study.analysis.figures import FIGURES, render
from study.analysis.layout import table2_grid
from study.analysis.options import Options
from study.analysis.output import table2_markdown
from study.protocol.presets import load_preset
from tests.study.test_analysis_frames import make_frames

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def user_study():
    preset = load_preset("paper-user-study")
    return analyze(make_frames(systems=("png", "cartesian", "scl"), participants=8, seed=4), preset=preset)


def ablation(name: str, seed: int):
    """The ablation preset ``name``, 11 participants walked through it (the paper's count)."""
    preset = load_preset(name)
    frames = make_frames(
        systems=preset.system_names,
        tasks=preset.task_names,
        recorded=preset.recorded_trials,
        questionnaires=False,
        final=preset.final,
        participants=11,
        seed=seed,
    )
    return frames, analyze(frames, preset=preset)


@pytest.fixture(scope="module")
def rotation():
    return ablation("paper-rotation-study", seed=5)


@pytest.fixture(scope="module")
def translation():
    return ablation("paper-translation-study", seed=6)


def test_write_puts_every_table_and_both_figures_in_the_folder(user_study, tmp_path):
    written = write(user_study, tmp_path / "out")
    names = {path.name for path in written}
    assert names == {
        "table2.csv",
        "table2.md",
        "reductions.csv",
        "anova.csv",
        "posthoc.csv",
        "wilcoxon.csv",
        "left_out.csv",
        "trials_used.csv",
        "summary.md",
        "likert_radar.png",
        "likert_radar.svg",
        "completion_time.png",
        "completion_time.svg",
    }
    assert all(path.parent == tmp_path / "out" and path.stat().st_size > 0 for path in written)
    table2 = pd.read_csv(tmp_path / "out" / "table2.csv")
    assert table2.columns.tolist() == ["task", "system", "metric", "mean", "se", "n", "se_n"]
    assert len(table2) == len(user_study.table2)


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_each_figure_is_a_valid_png_and_svg(user_study, name):
    png = render(user_study, name, "png")
    assert png is not None
    assert png.startswith(PNG_SIGNATURE)
    assert len(png) > 10_000
    svg = render(user_study, name, "svg")
    assert svg is not None
    root = ElementTree.fromstring(svg)
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert len(root.findall(".//{http://www.w3.org/2000/svg}path")) > 10


def test_an_unknown_figure_or_format_is_refused(user_study):
    with pytest.raises(KeyError, match="likert_radar, completion_time"):
        render(user_study, "histogram", "png")
    with pytest.raises(KeyError, match="png, svg"):
        render(user_study, "likert_radar", "pdf")


def test_without_likert_answers_there_is_no_radar(rotation, tmp_path):
    _, analysis = rotation
    assert render(analysis, "likert_radar", "png") is None
    names = {path.name for path in write(analysis, tmp_path)}
    assert "likert_radar.png" not in names
    assert "completion_time.svg" in names


def test_the_markdown_table2_has_the_papers_rows_and_column_groups(user_study):
    grid = table2_grid(user_study.table2, user_study.posthoc)
    assert [title for title, _ in grid.rows] == [
        "Banana Pick and Place",
        "Cereal Pick and Pour",
        "Cabinet Opening",
        "Overall",
    ]
    assert grid.columns == [
        ("Completion time [s]", "PnG"),
        ("Completion time [s]", "Cart."),
        ("Completion time [s]", "SCL"),
        ("NASA-TLX workload", "PnG"),
        ("NASA-TLX workload", "Cart."),
        ("NASA-TLX workload", "SCL"),
        ("Mode switches", "PnG"),
        ("Mode switches", "Cart."),
        ("Pauses", "PnG"),
        ("Pauses", "Cart."),
    ]


def test_a_png_cell_is_bold_exactly_where_the_reported_posthoc_p_against_cartesian_is_significant(user_study):
    grid = table2_grid(user_study.table2, user_study.posthoc)
    posthoc = user_study.posthoc.set_index(["metric", "task", "a", "b"])["p"]
    tasks = ["banana", "cereal", "cabinet", "overall"]
    metric_of = {
        "Completion time [s]": "completion_time_s",
        "NASA-TLX workload": "raw_tlx",
        "Mode switches": "mode_switches",
        "Pauses": "pauses",
    }
    for task, (_, cells) in zip(tasks, grid.rows, strict=True):
        for (group, system), shown in zip(grid.columns, cells, strict=True):
            if system != "PnG":
                assert shown.marks == ()
                continue
            significant = posthoc[(metric_of[group], task, "png", "cartesian")] < 0.05
            assert ("bold" in shown.marks) == significant


def test_table1_counts_first_choices_and_takes_p_from_the_posthoc_tests(rotation):
    frames, analysis = rotation
    table1 = analysis.table1.set_index("system")
    firsts = frames["rankings"].query("rank == 1")["system"].value_counts()
    for system in ("png", "png-vel", "cartesian"):
        assert table1.loc[system, "preferred"] == firsts.get(system, 0)
        assert table1.loc[system, "respondents"] == 11
    assert table1["preferred"].sum() == 11
    posthoc = analysis.posthoc.query("metric == 'completion_time_s' and task == 'rotation'")
    for row in posthoc[posthoc["a"] == "png"].itertuples():
        assert table1.loc[row.b, "p"] == row.p
        assert (
            table1.loc[row.b, "test"]
            == {"paired t": "paired t-test", "wilcoxon": "Wilcoxon signed-rank test"}[row.test]
            + ", Holm-corrected"
        )
    assert pd.isna(table1.loc["png", "p"])
    time = analysis.table2.query("metric == 'completion_time_s' and task == 'rotation'").set_index("system")
    assert table1["time_mean_s"].to_dict() == time["mean"].to_dict()


def test_the_translation_study_counts_the_preferred_system(translation, tmp_path):
    frames, analysis = translation
    table1 = analysis.table1.set_index("system")
    chosen = frames["rankings"]["system"].value_counts()
    assert table1["preferred"].to_dict() == {s: chosen.get(s, 0) for s in ("png", "cartesian")}
    assert (table1["respondents"] == 11).all()
    write(analysis, tmp_path)
    markdown = (tmp_path / "table1.md").read_text()
    assert markdown.splitlines()[0] == "|  | Translation PnG | Translation Cart. |"
    assert "| Pref. | " in markdown
    assert "| Time (s) | " in markdown


def test_a_user_study_has_no_table1(user_study):
    assert user_study.table1 is None


def test_a_one_task_table2_has_no_overall_row_repeating_it(rotation):
    _, analysis = rotation
    grid = table2_grid(analysis.table2, analysis.posthoc)
    assert [title for title, _ in grid.rows] == ["Rotation"]
    assert set(analysis.table2["task"]) == {"rotation", "overall"}  # the CSV keeps both, as the contract says


@pytest.mark.parametrize(
    ("preset_name", "systems", "questionnaires"),
    [
        ("paper-translation-study", ("png",), False),  # one narrow panel: one task, one system with data
        ("paper-user-study", ("png",), True),
        ("paper-user-study", ("png", "cartesian", "scl"), True),
    ],
)
def test_every_title_of_every_figure_fits_inside_it(preset_name, systems, questionnaires):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    preset = load_preset(preset_name)
    frames = make_frames(
        systems=systems,
        tasks=preset.task_names,
        recorded=preset.recorded_trials,
        questionnaires=questionnaires,
        participants=3,
        seed=7,
    )
    analysis = analyze(frames, preset=preset)
    drawn = 0
    for name, make in FIGURES.items():
        figure = make(analysis)
        if figure is None:
            continue
        canvas = FigureCanvasAgg(figure)
        canvas.draw()
        renderer = canvas.get_renderer()
        width = figure.bbox.width
        assert figure.get_suptitle() in [text.get_text() for text in figure.texts]
        for title in [*figure.texts, *(axes.title for axes in figure.axes)]:
            if not title.get_text():
                continue
            extent = title.get_window_extent(renderer)
            assert extent.x0 >= 0, (name, title.get_text(), extent)
            assert extent.x1 <= width, (name, title.get_text(), extent, width)
            drawn += 1
    assert drawn >= 2


def hand_made_table2() -> pd.DataFrame:
    """One task and metric, the three systems of the user study."""
    return pd.DataFrame(
        [("banana", system, "completion_time_s", mean, 1.0, 11) for system, mean in
         (("png", 76.8), ("cartesian", 111.9), ("scl", 120.0))],
        columns=["task", "system", "metric", "mean", "se", "n"],
    )  # fmt: skip


@pytest.mark.parametrize(
    ("significant", "marks"),
    [
        # The paper: "Bolded and underlined values indicate PnG was significantly different
        # than Cartesian and SCL systems, respectively." Nothing else marks PnG.
        ((), ()),
        ((("cartesian", "scl"),), ()),
        ((("png", "cartesian"),), ("bold",)),
        ((("png", "scl"),), ("underline",)),
        ((("scl", "png"),), ("underline",)),  # whichever system the pair names first
        ((("png", "cartesian"), ("png", "scl")), ("bold", "underline")),
        ((("png", "cartesian"), ("cartesian", "scl")), ("bold",)),
        ((("png", "scl"), ("cartesian", "scl")), ("underline",)),
    ],
)
def test_png_is_bold_only_against_cartesian_and_underlined_only_against_scl(significant, marks):
    pairs = [("png", "cartesian"), ("png", "scl"), ("cartesian", "scl")]
    pairs = [next((s for s in significant if set(s) == set(pair)), pair) for pair in pairs]
    posthoc = pd.DataFrame(
        [("completion_time_s", "banana", a, b, 0.01 if (a, b) in significant else 0.08) for a, b in pairs],
        columns=["metric", "task", "a", "b", "p"],
    )
    grid = table2_grid(hand_made_table2(), posthoc)
    ((_, cells),) = grid.rows
    shown = {system: cell.marks for (_, system), cell in zip(grid.columns, cells, strict=True)}
    assert set(shown["PnG"]) == set(marks)
    assert shown["Cart."] == shown["SCL"] == ()


# Table II's footnote: the standard error's unit, the correction, the timeouts


@pytest.mark.parametrize(
    ("correction", "words"),
    [("holm", "Holm-corrected"), ("bonferroni", "Bonferroni-corrected"), ("none", "uncorrected")],
)
def test_table2s_footnote_names_the_correction_and_that_the_paper_named_none(correction, words):
    frames = make_frames(systems=("png", "cartesian", "scl"), participants=4, seed=8)
    analysis = analyze(frames, preset=load_preset("paper-user-study"), options=Options(correction=correction))
    text = table2_markdown(analysis)
    footnote = text[text.rindex("|") :]
    assert words in footnote
    assert "the paper names no correction" in footnote
    assert "over participants" in footnote


def test_table2s_footnote_says_when_the_standard_error_pools_every_trial():
    frames = make_frames(systems=("png", "cartesian"), participants=4, seed=8)
    preset = load_preset("paper-user-study")
    pooled = table2_markdown(analyze(frames, preset=preset, options=Options(se="pooled")))
    assert "standard error over every counted trial (the workload: every block) pooled" in pooled
    plain = table2_markdown(analyze(frames, preset=preset))
    assert "Mean ± standard error over participants" in plain
    assert "pooled" not in plain


def test_table2s_footnote_counts_the_trials_that_ended_at_the_time_limit_per_task_and_system():
    frames = make_frames(systems=("png", "cartesian"), participants=4, seed=8)
    trials = frames["trials"]
    counted = trials.index[(trials["kind"] == "recorded") & (trials["outcome"] == "success")]
    banana_cartesian = [
        i for i in counted if trials.at[i, "task"] == "banana" and trials.at[i, "system"] == "cartesian"
    ]
    cabinet_png = [
        i for i in counted if trials.at[i, "task"] == "cabinet" and trials.at[i, "system"] == "png"
    ]
    ended = banana_cartesian[:2] + cabinet_png[:1]
    trials.loc[ended, "outcome"] = "timeout"
    trials.loc[ended, "completion_time_s"] = 300.0
    trials.loc[trials.index[(trials["kind"] == "practice")][:1], "outcome"] = (
        "timeout"  # practice: not counted
    )
    analysis = analyze(frames, preset=load_preset("paper-user-study"))
    text = table2_markdown(analysis)
    assert "Banana Pick and Place x Cart. 2" in text
    assert "Cabinet Opening x PnG 1" in text
    assert "Cereal" not in text[text.rindex("|") :], "only the cells with a timeout are listed"
    none = table2_markdown(analyze(make_frames(systems=("png", "cartesian"), participants=4, seed=8),
                                   preset=load_preset("paper-user-study")))  # fmt: skip
    assert "No trial ended at the time limit." in none


@pytest.mark.parametrize(
    ("systems", "said", "unsaid"),
    [
        (
            ("png", "cartesian", "scl"),
            ("bold: significantly different from Cart.", "underlined: from SCL"),
            (),
        ),
        (("png", "cartesian"), ("bold: significantly different from Cart.",), ("SCL", "underlined")),
        (("png", "scl"), ("underlined: significantly different from SCL",), ("Cart.", "bold")),
        # Without PnG no cell is marked, so no mark is explained.
        (("cartesian", "scl"), (), ("bold", "underlined", "significantly")),
    ],
)
def test_table2s_footnote_explains_only_the_marks_its_systems_can_bear(systems, said, unsaid):
    table2 = hand_made_table2()
    grid = table2_grid(table2[table2["system"].isin(systems)], pd.DataFrame())
    for words in said:
        assert words in grid.footnote
    for words in unsaid:
        assert words not in grid.footnote


def test_the_rotation_studys_table2_footnote_speaks_of_cartesian_only(rotation):
    # Its systems are PnG, PnG velocity control and Cartesian: no cell can be underlined.
    _, analysis = rotation
    text = table2_markdown(analysis)
    footnote = text[text.rindex("|") :]
    assert "PnG bold: significantly different from Cart." in footnote
    assert "SCL" not in footnote
    assert "underlined" not in footnote


# Table I's footnote: the standard error's unit of Table II's time rows, the timeouts


def table1_footnote(analysis, folder) -> str:
    write(analysis, folder)
    return (folder / "table1.md").read_text().splitlines()[-1]


def test_table1s_footnote_names_the_standard_errors_unit_it_shows(tmp_path):
    frames, _ = ablation("paper-rotation-study", seed=5)
    preset = load_preset("paper-rotation-study")
    pooled = analyze(frames, preset=preset, options=Options(se="pooled"))
    pooled_note = table1_footnote(pooled, tmp_path / "pooled")
    assert "standard error over every counted trial pooled as one observation" in pooled_note
    assert "over participants (each participant's mean is one value" not in pooled_note
    time_se = pooled.table2.query("metric == 'completion_time_s' and task == 'rotation'")
    assert (time_se["se_n"] == 11 * preset.recorded_trials).all(), "the SE shown is over the pooled trials"
    plain_note = table1_footnote(analyze(frames, preset=preset), tmp_path / "participants")
    assert "standard error over participants (each participant's mean is one value; n = 11)" in plain_note
    assert "pooled" not in plain_note


def test_table1s_footnote_counts_the_trials_that_ended_at_the_time_limit(tmp_path):
    frames, _ = ablation("paper-translation-study", seed=6)
    trials = frames["trials"]
    counted = trials.index[
        (trials["kind"] == "recorded") & (trials["outcome"] == "success") & (trials["system"] == "cartesian")
    ]
    trials.loc[counted[:3], "outcome"] = "timeout"
    trials.loc[counted[:3], "completion_time_s"] = load_preset(
        "paper-translation-study"
    ).settings.trial_time_limit_s
    analysis = analyze(frames, preset=load_preset("paper-translation-study"))
    note = table1_footnote(analysis, tmp_path)
    assert "ended at the time limit" in note
    assert "Translation x Cart. 3" in note
    assert "Translation x PnG" not in note, "only the cells with a timeout are listed"
