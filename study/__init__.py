"""The user study's domain: protocol presets, counterbalancing, questionnaires, the
participant flow's plan, metrics, tick logs and the tables they are stored in.
Imports neither FastAPI nor viser, nor the simulator."""

from study.errors import (
    AnswerError,
    CounterbalanceError,
    PlanError,
    PresetError,
    StepError,
    StudyError,
    UnknownPresetError,
)
from study.metrics import DEFAULT_PAUSE_S, TrialMetrics, trial_metrics
from study.protocol.counterbalance import order_for_slot, williams_square
from study.protocol.flow import Step, plan, system_labels
from study.protocol.presets import PRESET_NAMES, Preset, StudySettings, SystemSpec, TaskSpec, load_preset

__all__ = [
    "DEFAULT_PAUSE_S",
    "PRESET_NAMES",
    "AnswerError",
    "CounterbalanceError",
    "PlanError",
    "Preset",
    "PresetError",
    "Step",
    "StepError",
    "StudyError",
    "StudySettings",
    "SystemSpec",
    "TaskSpec",
    "TrialMetrics",
    "UnknownPresetError",
    "load_preset",
    "order_for_slot",
    "plan",
    "system_labels",
    "trial_metrics",
    "williams_square",
]
