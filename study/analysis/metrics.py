"""The quantities the paper's Table II reports, and the names the tables show.

Each metric is a column of one of the export's frames: the trials frame for the
per-trial metrics, the tlx frame for the workload.
"""

from __future__ import annotations

from dataclasses import dataclass

ALPHA = 0.05
"""The paper's threshold of significance for every test."""

MIN_PARTICIPANTS = 3
"""The fewest complete participants a test is run with (pingouin's repeated-measures
ANOVA divides by zero with two)."""

REFERENCE_SYSTEM = "png"
"""The system every reduction and Table I p value is taken against (the paper's)."""


@dataclass(frozen=True)
class Metric:
    key: str
    """The column in its frame (and in table2.csv's ``metric``)."""
    title: str
    noun: str
    """As the abstract says it: "reduced completion times by 31 %"."""
    frame: str
    """``trials`` (one value per recorded trial) or ``tlx`` (one per block)."""
    not_for: tuple[str, ...] = ()
    """Systems the metric means nothing for: the paper computes no mode switches or
    pauses for SCL, "as it did not have modes to switch between"."""


METRICS: tuple[Metric, ...] = (
    Metric("completion_time_s", "Completion time [s]", "completion times", "trials"),
    Metric("raw_tlx", "NASA-TLX workload", "workload", "tlx"),
    Metric("mode_switches", "Mode switches", "mode switches", "trials", not_for=("scl",)),
    Metric("pauses", "Pauses", "pauses", "trials", not_for=("scl",)),
)
"""Table II's column groups, in its order."""

SYSTEM_TITLES = {"png": "PnG", "png-vel": "PnG vel.", "cartesian": "Cart.", "scl": "SCL"}
"""The paper's short names for the systems; another system shows its own name."""

TASK_TITLES = {
    "banana": "Banana Pick and Place",
    "cereal": "Cereal Pick and Pour",
    "cabinet": "Cabinet Opening",
    "rotation": "Rotation",
    "translation": "Translation",
    "overall": "Overall",
}
"""The paper's names for the tasks; another task shows its scene's name."""

OVERALL = "overall"
"""The ``task`` of the rows over all tasks."""


def system_title(name: str) -> str:
    return SYSTEM_TITLES.get(name, name)


def task_title(name: str) -> str:
    return TASK_TITLES.get(name, name)


def metric(key: str) -> Metric:
    for candidate in METRICS:
        if candidate.key == key:
            return candidate
    raise KeyError(f"no metric {key!r}; the metrics: {', '.join(m.key for m in METRICS)}")
