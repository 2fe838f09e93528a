"""``write``: an analysis as files, the CSVs, the Markdown tables and the figures."""

from __future__ import annotations

from pathlib import Path

from study.analysis import figures
from study.analysis.analysis import Analysis
from study.analysis.layout import markdown, reduction_sentences, table1_grid, table2_grid
from study.analysis.metrics import task_title

CSV_TABLES = ("table2", "reductions", "anova", "posthoc", "wilcoxon", "left_out", "trials_used")
"""The CSV files every analysis writes (header only when a table is empty)."""


def write(analysis: Analysis, out_dir: Path) -> list[Path]:
    """Write every table and figure of ``analysis`` into ``out_dir`` (created if
    needed; files of the same names are replaced) and return the paths written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name in CSV_TABLES:
        written.append(_csv(getattr(analysis, name), out_dir / f"{name}.csv"))
    written.append(_text(out_dir / "table2.md", table2_markdown(analysis)))
    if analysis.table1 is not None:
        written.append(_csv(analysis.table1, out_dir / "table1.csv"))
        written.append(_text(out_dir / "table1.md", table1_markdown(analysis)))
    written.append(_text(out_dir / "summary.md", summary_markdown(analysis)))
    for name in figures.available(analysis):
        for fmt in figures.FORMATS:
            data = figures.render(analysis, name, fmt)
            if data is not None:
                path = out_dir / f"{name}.{fmt}"
                path.write_bytes(data)
                written.append(path)
    return written


def table1_markdown(analysis: Analysis) -> str:
    """Table I with its footnote; only for a study whose preset asks a final ranking or
    choice (the ablations)."""
    if analysis.table1 is None:
        raise ValueError(f"preset {analysis.preset.name} asks no final ranking or choice: it has no Table I")
    grid = table1_grid(analysis.table1, options=analysis.options, trials_used=analysis.trials_used)
    return markdown(grid)


def table2_markdown(analysis: Analysis) -> str:
    grid = table2_grid(
        analysis.table2, analysis.posthoc, options=analysis.options, trials_used=analysis.trials_used
    )
    return markdown(grid, corner="Task")


def summary_markdown(analysis: Analysis) -> str:
    """Everything a reader needs first: the tables, the reductions, who was left out."""
    preset = analysis.preset
    parts = [f"# {preset.title} (preset {preset.name} {preset.version}): results\n"]
    if analysis.table1 is not None:
        parts += ["## Table I\n", table1_markdown(analysis)]
    parts += ["## Table II\n", table2_markdown(analysis)]
    sentences = reduction_sentences(analysis.reductions)
    if sentences:
        parts += ["## Reductions (overall)\n", "\n".join(f"- {s}." for s in sentences) + "\n"]
    left = analysis.left_out
    parts.append(
        f"## Left out\n\n{left['participant'].nunique()} participant(s) left out of at least one analysis.\n"
    )
    parts += [f"- {row.participant} ({row.analysis}): {row.reason}" for row in left.itertuples()]
    if analysis.notes:
        parts += ["\n## Notes\n", "\n".join(f"- {note}." for note in analysis.notes)]
    tasks = ", ".join(task_title(task) for task in preset.task_names)
    parts.append(f"\nTasks: {tasks}.\n")
    return "\n".join(parts)


def _csv(table, path: Path) -> Path:  # type: ignore[no-untyped-def]
    table.to_csv(path, index=False)
    return path


def _text(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path
