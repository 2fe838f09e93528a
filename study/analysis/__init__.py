"""The paper's statistics and plots for one study (issue 10's ``study/analysis.py``,
here a package): the export's frames in (:func:`study.export.frames`), the tables,
tests and figures out. Pure: pandas DataFrames in, results out; no database, no web.
docs/analysis.md says what each table holds and which tests it runs.
"""

from study.analysis.analysis import FRAMES, Analysis, analyze
from study.analysis.output import write

__all__ = ["FRAMES", "Analysis", "analyze", "write"]
