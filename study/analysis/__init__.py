"""The paper's statistics and plots for one study (issue 10's ``study/analysis.py``,
here a package): the export's frames in (:func:`study.export.frames`), the tables,
tests and figures out. Pure: pandas DataFrames in, results out; no database, no web.
docs/analysis.md says what each table holds and which tests it runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from study.analysis.analysis import FRAMES, Analysis, analyze
    from study.analysis.output import write

__all__ = ["FRAMES", "Analysis", "analyze", "write"]


def __getattr__(name: str) -> Any:
    """The package's names, imported when first asked for: pingouin and matplotlib take
    seconds to import, and a web server or a command that never analyses need not."""
    if name in ("FRAMES", "Analysis", "analyze"):
        from study.analysis import analysis

        return getattr(analysis, name)
    if name == "write":
        from study.analysis.output import write

        return write
    raise AttributeError(f"module 'study.analysis' has no attribute {name!r}")
