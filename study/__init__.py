"""The user study's domain: metrics now; tables, protocols, counterbalancing and the
participant flow to come. Imports neither FastAPI nor viser, nor the simulator."""

from study.metrics import DEFAULT_PAUSE_S, TrialMetrics, trial_metrics

__all__ = ["DEFAULT_PAUSE_S", "TrialMetrics", "trial_metrics"]
