"""Demo studies: simulated participants, walked through the real flow with synthesized
trial logs (``pointandgo demo-study``; docs/study.md, "Demo study")."""

from server.demo.demo_study import (
    DEFAULT_PARTICIPANTS,
    DEFAULT_PRESET,
    MAX_PARTICIPANTS,
    MIN_PARTICIPANTS,
    STATES,
    DemoError,
    DemoStudy,
    check,
    make_demo_study,
)

__all__ = [
    "DEFAULT_PARTICIPANTS",
    "DEFAULT_PRESET",
    "MAX_PARTICIPANTS",
    "MIN_PARTICIPANTS",
    "STATES",
    "DemoError",
    "DemoStudy",
    "check",
    "make_demo_study",
]
