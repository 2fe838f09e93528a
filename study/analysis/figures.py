"""The figures: the median Likert radar plots of the paper's Fig. 5 (one per task and
one across all tasks, the systems overlaid) and the completion times per task (a box
per system, each participant's mean as a dot).

Figures are drawn on :class:`matplotlib.figure.Figure` with the Agg canvas, never
through pyplot: no display, no global state, safe in the web server's threads.
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, cast

import numpy as np
from matplotlib.figure import Figure
from matplotlib.projections.polar import PolarAxes

from study.analysis.descriptives import per_task_and_overall
from study.analysis.metrics import OVERALL, system_title, task_title
from study.protocol.questionnaires import LIKERT_ITEMS, LIKERT_POINTS

if TYPE_CHECKING:
    from study.analysis.analysis import Analysis

FORMATS = ("png", "svg")
DPI = 150
"""Dots per inch of the PNG files: sharp on a page and in a paper draft."""
PANEL_IN = 3.2
"""Width and height of one panel [in]."""
MIN_WIDTH_IN = 6.0
"""The narrowest figure [in]: a one-task study's single panel still fits its title."""
COLOURS = ("#1f5fa8", "#c4451c", "#2e7d32", "#6a3d9a", "#8d6e00")
"""One colour per system, in the preset's order (dark enough for 4.5:1 on white)."""


def likert_radar(analysis: Analysis) -> Figure | None:
    """Fig. 5: per task and across all tasks, each system's median rating of each item
    (1 least, 7 most favourable). Across all tasks: the median of every rating."""
    cells = analysis.cells.get("likert")
    if cells is None or cells.values.empty:
        return None
    values = cells.values
    panels = [*cells.tasks, *([OVERALL] if len(cells.tasks) > 1 else [])]
    figure = Figure(figsize=(max(PANEL_IN * len(panels), MIN_WIDTH_IN), PANEL_IN + 0.6), layout="constrained")
    items = [item for item in LIKERT_ITEMS if item.key in set(values["item"])]
    angles = np.linspace(0.0, 2 * math.pi, len(items), endpoint=False)
    for number, task in enumerate(panels, start=1):
        axes = cast(PolarAxes, figure.add_subplot(1, len(panels), number, projection="polar"))
        chosen = values if task == OVERALL else values[values["task"] == task]
        medians = chosen.groupby(["system", "item"])["value"].median()
        for colour, system in zip(COLOURS, cells.systems, strict=False):
            radii = [float(medians.get((system, item.key), math.nan)) for item in items]
            closed_angles, closed_radii = [*angles, angles[0]], [*radii, radii[0]]
            axes.plot(closed_angles, closed_radii, color=colour, linewidth=1.8, label=system_title(system))
            axes.fill(closed_angles, closed_radii, color=colour, alpha=0.12)
        axes.set_theta_offset(math.pi / 2)  # the first item at the top, as in Fig. 5
        axes.set_rlabel_position(180 / len(items))  # the scale between the first two items
        axes.set_xticks(angles, [item.title for item in items])
        axes.set_ylim(0, LIKERT_POINTS.stop - 1)
        axes.set_yticks(list(LIKERT_POINTS))
        axes.tick_params(axis="y", labelsize=7)
        axes.set_title("Across all tasks" if task == OVERALL else task_title(task), fontsize=10, pad=16)
    figure.legend(*axes.get_legend_handles_labels(), loc="outside lower center", ncols=len(cells.systems))
    figure.suptitle("Median Likert ratings (1 least, 7 most favourable)", fontsize=11)
    return figure


def completion_time(analysis: Analysis) -> Figure | None:
    """Completion time per task and overall: a box per system over the participants'
    means, each participant a dot."""
    cells = analysis.cells.get("completion_time_s")
    if cells is None or cells.values.empty:
        return None
    values = per_task_and_overall(cells)
    panels = [*cells.tasks, *([OVERALL] if len(cells.tasks) > 1 else [])]
    figure = Figure(figsize=(max(PANEL_IN * len(panels), MIN_WIDTH_IN), PANEL_IN + 0.4), layout="constrained")
    spread = np.random.default_rng(0)
    for number, task in enumerate(panels, start=1):
        axes = figure.add_subplot(1, len(panels), number)
        samples = [
            values.loc[(values["task"] == task) & (values["system"] == s), "value"] for s in cells.systems
        ]
        positions = range(1, len(samples) + 1)
        axes.boxplot(
            samples, positions=positions, widths=0.5, showfliers=False, medianprops={"color": "black"}
        )
        for position, sample, colour in zip(positions, samples, COLOURS, strict=False):
            jitter = spread.uniform(-0.12, 0.12, len(sample))
            axes.scatter(position + jitter, sample, s=14, color=colour, alpha=0.8, zorder=3)
        axes.set_xticks(list(positions), [system_title(system) for system in cells.systems])
        axes.set_title("Overall" if task == OVERALL else task_title(task), fontsize=10)
        axes.set_ylim(bottom=0)
        if number == 1:
            axes.set_ylabel("Completion time [s]")
    figure.suptitle("Completion time per participant (mean of their recorded trials)", fontsize=11)
    return figure


FIGURES: dict[str, Callable[[Analysis], Figure | None]] = {
    "likert_radar": likert_radar,
    "completion_time": completion_time,
}
"""Every figure by name (its file names: ``<name>.png``, ``<name>.svg``)."""


def available(analysis: Analysis) -> list[str]:
    """The figures the analysis has data for."""
    return [name for name in FIGURES if _has_data(analysis, name)]


def _has_data(analysis: Analysis, name: str) -> bool:
    key = "likert" if name == "likert_radar" else "completion_time_s"
    cells = analysis.cells.get(key)
    return cells is not None and not cells.values.empty


def render(analysis: Analysis, name: str, fmt: str) -> bytes | None:
    """Figure ``name`` as ``fmt`` (png or svg) bytes; None when there is no data for it."""
    if name not in FIGURES or fmt not in FORMATS:
        raise KeyError(f"no figure {name}.{fmt}; the figures: {', '.join(FIGURES)} as {', '.join(FORMATS)}")
    figure = FIGURES[name](analysis)
    if figure is None:
        return None
    buffer = io.BytesIO()
    figure.savefig(buffer, format=fmt, dpi=DPI, metadata=_metadata(fmt))
    return buffer.getvalue()


def _metadata(fmt: str) -> dict[str, str | None]:
    """No creation date in the files: the same data give the same bytes."""
    return {"Date": None} if fmt == "svg" else {}
