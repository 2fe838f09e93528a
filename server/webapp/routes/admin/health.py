"""The live sessions' health: how each session this server runs keeps up (its real-time
factor, its ticks' cost, the time from an input to the view that shows it), for an
experimenter watching a busy server and for the load benchmark (benchmarks/bots.py).

A session is named by what it runs (a study trial's row id, or the sandbox), never by
its token: the token drives the session, and an experimenter's page has no use for it.
"""

from __future__ import annotations

from typing import Any

from server.webapp.deps import SessionsDep
from server.webapp.security import admin_router

router = admin_router(tags=["admin: health"])

HEALTH_FIELDS = (
    *("scene", "system", "started", "t", "real_time_factor", "slips"),
    *("tick_cost_ms", "input_to_view_ms", "input_stale", "frames_sent"),
)
"""What each session's state says of its health (server/live/loop.py state())."""


@router.get("/api/admin/live-sessions")
def live_sessions(sessions: SessionsDep) -> dict[str, Any]:
    """Every live session this instance (``instance``: its name) runs: a study trial's
    (its ``trial_id``) or the sandbox's, with its loop's health and its process id. A
    session's figures are its state's, at most a state period old: the real-time factor
    over the last second, the tick cost and input-to-view percentiles over its recent
    samples [ms]."""
    running = []
    for session in sessions.running():
        state = session.state()
        health = {key: state.get(key) for key in HEALTH_FIELDS}
        trial_id = session.trial.trial_id if session.trial is not None else None
        running.append({"trial_id": trial_id, "pid": session.pid, **health})
    return {"instance": sessions.settings.instance, "sessions": running}
