"""A study's Results page, ``GET /admin/studies/{study_id}/results``: the paper's
tables (Table II; Table I for the ablation presets), the reductions, the ANOVA, the
post-hoc and Wilcoxon tests, who was left out and why, and the figures, served from
``GET /admin/studies/{study_id}/results/{figure}.{png|svg}`` (docs/analysis.md).

The page reads the study's frames (``study.export.frames``) on every request and
analyses them once per state of the data: the analysis and the rendered figures are
kept, per study, under a digest of the frames, so the page and its figures cost one
analysis between two changes. A study with too little data says what is missing.

``?correction=holm|bonferroni|none`` and ``?se=participants|pooled`` choose the
correction and Table II's standard error (:mod:`study.analysis.options`); another
value is refused (400) with the valid ones.
"""

from __future__ import annotations

import hashlib
import json
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from fastapi import HTTPException, Query, Request, status
from fastapi.responses import HTMLResponse, Response
from sqlmodel import Session

from server.webapp.deps import DatabaseDep
from server.webapp.routes.admin.forms import find_study, page, study_url
from server.webapp.routes.admin.ids import RowId
from server.webapp.security import admin_router
from study.analysis.layout import Grid, p_text, reduction_sentences, table1_grid, table2_grid
from study.analysis.metrics import ALPHA, MIN_PARTICIPANTS, metric, system_title, task_title
from study.analysis.options import (
    CORRECTION_TITLES,
    CORRECTIONS,
    DEFAULT_CORRECTION,
    DEFAULT_SE,
    SE_UNITS,
    AnalysisOptionError,
    Options,
)
from study.export import FRAMES, frames
from study.protocol.presets import Preset
from study.storage.tables import Study

if TYPE_CHECKING:
    from study.analysis import Analysis

router = admin_router(tags=["admin: results"])

FIGURE_TITLES = {
    "likert_radar": "Median Likert ratings per task and across all tasks (the paper's Fig. 5)",
    "completion_time": "Completion time per task: a box per system, each participant a dot",
}
"""Every figure of ``study.analysis.figures.FIGURES``, with its caption (a test checks
they agree: the figures module, matplotlib and pingouin, loads with the first
analysis, not with the app)."""
MEDIA_TYPES = {"png": "image/png", "svg": "image/svg+xml"}
"""``study.analysis.figures.FORMATS`` and how each is served."""
KEPT_STATES = 8
"""Analyses (with their figures) kept in memory: a few studies' latest states."""


@dataclass
class _State:
    analysis: Analysis
    figures: dict[tuple[str, str], bytes | None]


_kept: OrderedDict[tuple[int, str, Options], _State] = OrderedDict()
_lock = threading.Lock()
"""Guards ``_kept``, and rendering: matplotlib's font cache is not thread-safe."""


def _state(session: Session, study: Study, options: Options | None = None) -> _State:
    """The study's analysis with ``options`` for its data as they are now (computed, or
    kept from before)."""
    options = options or Options()
    assert study.id is not None
    data = frames(session, study.id)
    digest = hashlib.sha256(json.dumps(study.protocol, sort_keys=True).encode())
    for name in FRAMES:
        digest.update(data[name].to_csv(index=False).encode())
    key = (study.id, digest.hexdigest(), options)
    with _lock:
        if key in _kept:
            _kept.move_to_end(key)
            return _kept[key]
    from study.analysis import analyze

    state = _State(analyze(data, preset=Preset.from_protocol(study.protocol), options=options), {})
    with _lock:
        _kept[key] = state
        while len(_kept) > KEPT_STATES:
            _kept.popitem(last=False)
    return state


def _figure(state: _State, name: str, fmt: str) -> bytes | None:
    from study.analysis.figures import render

    with _lock:
        if (name, fmt) not in state.figures:
            state.figures[(name, fmt)] = render(state.analysis, name, fmt)
        return state.figures[(name, fmt)]


@router.get("/admin/studies/{study_id}/results", response_class=HTMLResponse)
def results_page(
    request: Request,
    study_id: RowId,
    db: DatabaseDep,
    correction: str = Query(DEFAULT_CORRECTION, description=f"One of {', '.join(CORRECTIONS)}."),
    se: str = Query(DEFAULT_SE, description=f"Table II's standard error: one of {', '.join(SE_UNITS)}."),
) -> Response:
    """The study's tables, tests and figures, or what is missing for them."""
    try:
        options = Options(correction=correction, se=se)
    except AnalysisOptionError as error:
        raise HTTPException(status.HTTP_400_BAD_REQUEST, str(error)) from None
    study = find_study(db, study_id)
    analysis = _state(db, study, options).analysis
    return page(request, "admin/results.html", _context(study, analysis))


@router.get(
    "/admin/studies/{study_id}/results/{figure}.{fmt}",
    response_class=Response,
    responses={
        200: {"content": {"image/png": {}, "image/svg+xml": {}}, "description": "The figure."},
        404: {"description": "No such study or figure, or no data for the figure yet."},
    },
)
def results_figure(study_id: RowId, figure: str, fmt: str, db: DatabaseDep) -> Response:
    """A figure of the study's results as PNG or SVG."""
    if figure not in FIGURE_TITLES or fmt not in MEDIA_TYPES:
        raise HTTPException(
            status.HTTP_404_NOT_FOUND,
            f"no figure {figure}.{fmt}; the figures: {', '.join(FIGURE_TITLES)}, "
            f"each as {' or '.join(MEDIA_TYPES)}",
        )
    state = _state(db, find_study(db, study_id))
    data = _figure(state, figure, fmt)
    if data is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no data for {figure} yet in study {study_id}")
    return Response(data, media_type=MEDIA_TYPES[fmt], headers={"Cache-Control": "no-store"})


def _context(study: Study, analysis: Analysis) -> dict[str, Any]:
    from study.analysis.figures import available

    left = analysis.left_out
    return {
        "study": study,
        "study_url": study_url(study.id),
        "preset": analysis.preset,
        "has_results": analysis.has_results,
        "min_participants": MIN_PARTICIPANTS,
        "alpha": ALPHA,
        "counts": _who_counts(analysis),
        "options": analysis.options,
        "corrections": list(CORRECTIONS),
        "se_units": list(SE_UNITS),
        "correction_title": CORRECTION_TITLES[analysis.options.correction],
        "table1": _grid_view(
            table1_grid(analysis.table1, options=analysis.options, trials_used=analysis.trials_used)
        )
        if analysis.table1 is not None
        else None,
        "table2": _grid_view(
            table2_grid(
                analysis.table2, analysis.posthoc, options=analysis.options, trials_used=analysis.trials_used
            )
        )
        if analysis.has_results
        else None,
        "reductions": reduction_sentences(analysis.reductions),
        "anova": [_anova_view(row) for row in analysis.anova.to_dict("records")],
        "posthoc": [_posthoc_view(row) for row in analysis.posthoc.to_dict("records")],
        "wilcoxon": [_wilcoxon_view(row) for row in analysis.wilcoxon.to_dict("records")],
        "left_out": left.to_dict("records"),
        "left_out_count": left["participant"].nunique(),
        "trials_used": analysis.trials_used.to_dict("records"),
        "notes": analysis.notes,
        "figures": [(name, FIGURE_TITLES[name]) for name in available(analysis)],
    }


def _who_counts(analysis: Analysis) -> list[tuple[str, int | None, list[str]]]:
    """Per analysis: its title, how many participants have every task and system of it
    that has data (None: no data at all yet), and the tasks and systems that have none
    yet (left out of it)."""
    rows = []
    for key, cells in analysis.cells.items():
        title, skipped = ("Likert items", ()) if key == "likert" else (metric(key).title, metric(key).not_for)
        tasks = [task for task in analysis.preset.task_names if task not in cells.tasks]
        systems = [
            system
            for system in analysis.preset.system_names
            if system not in skipped and system not in cells.systems
        ]
        anything = bool(cells.tasks and cells.systems)
        rows.append((title, len(cells.participants) if anything else None, [*tasks, *systems]))
    return rows


def _grid_view(grid: Grid) -> dict[str, Any]:
    """The grid with its column groups as (title, span) runs, for a two-row header."""
    groups: list[list[Any]] = []
    for group, _ in grid.columns:
        if groups and groups[-1][0] == group:
            groups[-1][1] += 1
        else:
            groups.append([group, 1])
    return {
        "groups": groups,
        "columns": [column for _, column in grid.columns],
        "rows": grid.rows,
        "footnote": grid.footnote,
        "grouped": any(group for group, _ in grid.columns),
    }


def _number(value: Any, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}"


def _anova_view(row: dict[str, Any]) -> dict[str, Any]:
    return {
        "metric": metric(row["metric"]).title,
        "source": row["source"],
        "F": f"F({row['ddof1']}, {row['ddof2']}) = {_number(row['F'])}",
        "p_unc": p_text(row["p_unc"]),
        "mauchly": f"W = {_number(row['mauchly_W'], 3)}, p = {p_text(row['mauchly_p'])}",
        "eps_gg": _number(row["eps_gg"], 3),
        "p_gg": p_text(row["p_gg"]),
        "p": p_text(row["p"]) + (" (GG)" if row["corrected"] else ""),
        "significant": row["p"] < ALPHA,
        "ng2": _number(row["ng2"], 3),
        "n": row["n"],
    }


def _posthoc_view(row: dict[str, Any]) -> dict[str, Any]:
    return {
        "metric": metric(row["metric"]).title,
        "task": task_title(row["task"]),
        "pair": f"{system_title(row['a'])} vs {system_title(row['b'])}",
        "means": f"{_number(row['mean_a'], 1)} vs {_number(row['mean_b'], 1)}",
        "t": f"t({_number(row['dof'], 0)}) = {_number(row['t'])}",
        "p_unc": p_text(row["p_unc"]),
        "p_adjusted": p_text(row["p_adjusted"]),
        "shapiro_p": p_text(row["shapiro_p"]),
        "wilcoxon_p_adjusted": p_text(row["wilcoxon_p_adjusted"]),
        "test": row["test"],
        "p": p_text(row["p"]),
        "significant": row["p"] < ALPHA,
        "hedges": _number(row["hedges"]),
        "n": row["n"],
    }


def _wilcoxon_view(row: dict[str, Any]) -> dict[str, Any]:
    return {
        "task": task_title(row["task"]),
        "item": row["item"],
        "pair": f"{system_title(row['a'])} vs {system_title(row['b'])}",
        "medians": f"{_number(row['median_a'], 1)} vs {_number(row['median_b'], 1)}",
        "W": _number(row["W"], 1),
        "p_unc": p_text(row["p_unc"]),
        "p_adjusted": p_text(row["p_adjusted"]),
        "significant": row["p_adjusted"] < ALPHA,
        "n": row["n"],
    }
