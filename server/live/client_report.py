"""What a live session's page says about itself, kept so that a trial can be flagged.

About once a second the page reports the rate at which it sends input and
whether it has lowered what its 3D view costs (a page whose script is starved
by a slow view sends input too rarely for the arm to follow the stick), and
how it lays out its two views (:data:`LAYOUTS`). The session's state keeps the
latest report and how long, since the trial began, the page has sent input
too slowly; a study trial's log keeps each layout the page showed (a ``view``
event, docs/trial-log.md).
"""

from __future__ import annotations

from dataclasses import dataclass

LAYOUTS = {
    "inset": "the seat's view large, the view from above small in its corner",
    "enlarged": "the seat's view large, the view from above enlarged over half of it",
    "swapped": "the view from above large, the seat's view small in its corner",
}
"""How a page shows its two views (server/live/cameras.py), in words for the codebook."""
SLOW_SEND_HZ = 30.0
"""A page sending input less often than this is slow (it sends at 60 Hz when well)."""
REPORT_INTERVAL_S = 0.5
"""A session takes at most one report in this long [s] (a page reports about once a
second); the others are ignored, without a word (a page that sent them as fast as it
could made a trial's log hold a layout per report)."""
MAX_LAYOUT_EVENTS = 120
"""A trial's log keeps at most this many layouts (``view`` events): one change every
half second of a two-minute trial, the fastest the session takes reports for that long,
more than any participant makes; the rest of the trial's changes are not logged."""
MAX_REPORT_GAP_S = 2.0
"""A report speaks for the time since the previous one, but for no more than this
(reports come about once a second; a gap is a page that was away)."""


@dataclass(frozen=True)
class ClientReport:
    send_hz: float  # input messages a second the page sent, over its last second
    view_reduced: bool  # whether the page has lowered its view's cost
    layout: str | None = None  # how it shows its views (one of LAYOUTS; None: it did not say)


class ClientHealth:
    """The page's reports over one trial. Not thread-safe: its owner locks."""

    def __init__(self) -> None:
        self.latest: ClientReport | None = None
        self.slow_s = 0.0
        self._since_s: float | None = None  # the previous report, or the trial's start

    def reset(self, now_s: float) -> None:
        """A new trial begins at ``now_s`` [s, monotonic]: no slow time yet."""
        self.slow_s = 0.0
        self._since_s = now_s

    def report(self, report: ClientReport, now_s: float) -> None:
        """A report that arrived at ``now_s`` [s, monotonic]: it covers the time since the
        previous report (or the trial's start), up to MAX_REPORT_GAP_S."""
        if report.send_hz < SLOW_SEND_HZ and self._since_s is not None:
            self.slow_s += min(max(0.0, now_s - self._since_s), MAX_REPORT_GAP_S)
        self._since_s = now_s
        self.latest = report

    def as_record(self) -> dict[str, float | bool | str | None] | None:
        """The state's ``client`` field (None before the first report)."""
        if self.latest is None:
            return None
        return {
            "send_hz": self.latest.send_hz,
            "view_reduced": self.latest.view_reduced,
            "layout": self.latest.layout,
            "slow_s": round(self.slow_s, 3),
        }
