"""Demo studies: simulated participants, walked through the real flow with synthesized
trial logs (``pointandgo demo-study``; docs/study.md, "Demo study").

The package's modules: ``demo_study`` (making one: :func:`~server.demo.demo_study.make_demo_study`),
``workers`` and ``walk`` (the participants' walks), ``timeline``, ``path``, ``motion`` and
``tasks`` (a trial's log), ``answers`` (questionnaires), ``profiles`` (the paper's figures).
This module holds only the command's limits, so that the command line can show them
without importing the simulation.
"""

from study.protocol.presets import MAIN_PRESET

DEFAULT_PRESET = MAIN_PRESET
DEFAULT_PARTICIPANTS = 8
"""Five who finish (enough for the results page's statistics), and one of each other
state: withdrawn, part way, not started."""
MIN_PARTICIPANTS = 4
"""One who finishes and one of each other state."""
MAX_PARTICIPANTS = 40
"""A demo of more would take minutes (a finished participant of the user study is
about 190 000 ticks, 3-4 s of CPU)."""
