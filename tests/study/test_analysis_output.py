"""The files: CSVs with their columns, the Markdown tables in the paper's layouts,
Table I of the ablation presets, the figures as valid PNG and SVG."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import pandas as pd
import pytest

from study.analysis import analyze, write
from study.analysis.figures import FIGURES, render
from study.analysis.layout import table2_grid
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
    assert table2.columns.tolist() == ["task", "system", "metric", "mean", "se", "n"]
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
            == {"paired t": "paired t-test", "wilcoxon": "Wilcoxon signed-rank test"}[row.test] + ", Holm"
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
