"""From the export's frames to one value per participant, task and system.

A participant's repeated trials are aggregated first, so that every statistic has
the participant as its unit (the repeated-measures design of the paper):

- Trials: the trials Table II counts (:mod:`study.analysis.counting`, the one
  definition trials.csv's ``counts`` column is written from too): recorded, ended in
  ``success`` or ``timeout``, the latest such attempt of a step. A timeout counts
  with its logged values: its completion time is the time limit (a lower bound of
  the time the participant needed), its mode switches and pauses those made until
  then. A cell is the mean of the participant's counted trials in that task x
  system (two in the user study).
- NASA-TLX: the block's raw TLX (one per task x system).
- Likert: the block's rating of each item.

A statistic over systems and tasks needs every cell of a participant: a
participant who lacks one is left out of that metric (complete cases), with the
cells they lack (:class:`Cells` ``left_out``). Excluded participants, and those
whose data were deleted on request, are left out of everything
(:func:`study.analysis.counting.eligible`); withdrawn participants count where their
cells are complete.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import pandas as pd

from study.analysis.counting import LEFT_OUT_COLUMNS, counted_trials
from study.analysis.metrics import Metric

OBSERVATION_COLUMNS = ["participant", "task", "system", "value"]


@dataclass(frozen=True)
class Cells:
    """One measure per participant x task x system, for the participants with every cell."""

    analysis: str
    """The metric's key, or ``likert``."""
    values: pd.DataFrame
    """participant, task, system, value (for Likert also item), complete cases only."""
    tasks: tuple[str, ...]
    systems: tuple[str, ...]
    left_out: pd.DataFrame
    """participant, analysis, reason: who is not in ``values``, and why."""
    notes: list[str] = field(default_factory=list)
    observations: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=OBSERVATION_COLUMNS))
    """participant, task, system, value: every counted trial (a trial metric) or block
    (the workload) that ``values`` averages, of the same participants, tasks and
    systems (for a standard error over pooled observations)."""

    @property
    def participants(self) -> list[str]:
        return sorted(self.values["participant"].unique())


def metric_cells(
    metric: Metric,
    frames: Mapping[str, pd.DataFrame],
    *,
    tasks: Sequence[str],
    systems: Sequence[str],
    allowed: set[str] | None,
    statuses: Mapping[str, str],
) -> Cells:
    """``metric`` per participant x task x system (see the module's aggregation)."""
    frame = frames.get(metric.frame, pd.DataFrame())
    if metric.frame == "trials":
        frame = counted_trials(frame)
    long = _long(frame, metric.key, allowed)
    systems = [system for system in systems if system not in metric.not_for]
    cells = _complete(metric.key, long, tasks, systems, (), allowed, statuses)
    return replace(cells, observations=_observations(frame, metric.key, cells))


def _observations(frame: pd.DataFrame, column: str, cells: Cells) -> pd.DataFrame:
    """Every value of ``column`` in ``frame`` that a cell of ``cells`` averages."""
    if cells.values.empty:
        return pd.DataFrame(columns=OBSERVATION_COLUMNS)
    rows = frame[["participant", "task", "system", column]].dropna(subset=[column])
    kept = (
        rows["participant"].isin(cells.participants)
        & rows["task"].isin(cells.tasks)
        & rows["system"].isin(cells.systems)
    )
    return rows[kept].rename(columns={column: "value"}).astype({"value": float}).reset_index(drop=True)


def likert_cells(
    likert: pd.DataFrame,
    *,
    items: Sequence[str],
    tasks: Sequence[str],
    systems: Sequence[str],
    allowed: set[str] | None,
    statuses: Mapping[str, str],
) -> Cells:
    """Every Likert rating per participant x task x system x item."""
    long = likert.rename(columns={"rating": "value"}) if "rating" in likert else pd.DataFrame()
    if not long.empty:
        long = long[list(long.columns.intersection(["participant", "task", "system", "item", "value"]))]
        long = long.dropna(subset=["value"])
        if allowed is not None:
            long = long[long["participant"].isin(allowed)]
        long = long.groupby(["participant", "task", "system", "item"], as_index=False)["value"].mean()
    return _complete("likert", long, tasks, systems, tuple(items), allowed, statuses)


def _long(frame: pd.DataFrame, column: str, allowed: set[str] | None) -> pd.DataFrame:
    """participant, task, system, value: the mean of ``column`` per cell (missing values skipped)."""
    if frame.empty or column not in frame:
        return pd.DataFrame(columns=["participant", "task", "system", "value"])
    rows = frame[["participant", "task", "system", column]].dropna(subset=[column])
    if allowed is not None:
        rows = rows[rows["participant"].isin(allowed)]
    rows = rows.astype({column: float})
    cells = rows.groupby(["participant", "task", "system"], as_index=False)[column].mean()
    return cells.rename(columns={column: "value"})


def _complete(
    analysis: str,
    long: pd.DataFrame,
    tasks: Sequence[str],
    systems: Sequence[str],
    items: tuple[str, ...],
    allowed: set[str] | None,
    statuses: Mapping[str, str],
) -> Cells:
    """The complete cases of ``long`` over the tasks and systems that have any data;
    everyone ``allowed`` without a complete set is left out, with the cells they lack."""
    notes = []
    silent = sorted((allowed or set()) - (set(long["participant"]) if not long.empty else set()))
    no_data = [(code, analysis, _prefix(statuses.get(code)) + "no data yet") for code in silent]
    present_tasks = set(long["task"]) if not long.empty else set()
    present_systems = set(long["system"]) if not long.empty else set()
    kept_tasks: tuple[str, ...] = tuple(task for task in tasks if task in present_tasks)
    kept_systems: tuple[str, ...] = tuple(system for system in systems if system in present_systems)
    for kind, names, present in (("task", tasks, kept_tasks), ("system", systems, kept_systems)):
        missing = [name for name in names if name not in present]
        if missing and present:
            notes.append(f"{analysis}: no data yet for {kind} {', '.join(missing)}, left out")
    if long.empty or not kept_tasks or not kept_systems:
        left_out = pd.DataFrame(no_data + _everyone(long, analysis, statuses), columns=LEFT_OUT_COLUMNS)
        columns = ["participant", "task", "system", *(["item"] if items else []), "value"]
        return Cells(analysis, pd.DataFrame(columns=columns), kept_tasks, kept_systems, left_out, notes)
    long = long[long["task"].isin(kept_tasks) & long["system"].isin(kept_systems)]
    wanted = pd.MultiIndex.from_product(
        [kept_tasks, kept_systems, *([items] if items else [])],
        names=["task", "system", *(["item"] if items else [])],
    )
    key_columns = list(wanted.names)
    kept: list[str] = []
    left = no_data
    for participant, rows in long.groupby("participant"):
        have = pd.MultiIndex.from_frame(rows[key_columns])
        lacking = wanted.difference(have)
        if lacking.empty:
            kept.append(str(participant))
        else:
            left.append((participant, analysis, _reason(lacking, statuses.get(str(participant)))))
    values = long[long["participant"].isin(kept)].reset_index(drop=True)
    left_out = pd.DataFrame(sorted(left), columns=LEFT_OUT_COLUMNS)
    return Cells(analysis, values, kept_tasks, kept_systems, left_out, notes)


def _reason(lacking: pd.MultiIndex, status: str | None) -> str:
    """The cells a participant lacks, in words: "no cereal x png, cabinet x png"."""
    cells = sorted({" x ".join(str(part) for part in key[:2]) for key in lacking})
    shown = ", ".join(cells[:6]) + (f" and {len(cells) - 6} more" if len(cells) > 6 else "")
    return f"{_prefix(status)}no {shown}"


def _prefix(status: str | None) -> str:
    """A status that explains missing cells (a participant not finished, or gone)."""
    return f"{status}; " if status in ("withdrawn", "enrolled", "active") else ""


def _everyone(long: pd.DataFrame, analysis: str, statuses: Mapping[str, str]) -> list[tuple[str, str, str]]:
    """Everyone with data when no task or system has enough to be analysed."""
    codes = sorted(set(long["participant"])) if not long.empty else []
    return [(code, analysis, _prefix(statuses.get(code)) + "no complete task x system") for code in codes]
