"""The analysis's choices where the paper leaves room: the correction of the post-hoc
tests for multiple comparisons, and the unit of Table II's standard error.

The paper ran "a post-hoc pairwise t-test" at p < 0.05 and names no correction; Holm's
is the default here (it holds the chance of any false positive in a family at alpha,
as Bonferroni's does, and rejects at least as much). ``none`` is what the paper may
have done, ``bonferroni`` the most common choice.

The paper's standard errors come back when every trial (every questionnaire block,
for the workload) counts as one observation; here the default is one value per
participant (their mean), the unit the tests use and the sounder one for repeated
measures: a participant's trials are not independent. ``pooled`` gives the paper's,
so that a lab can set its numbers beside the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass

from study.errors import StudyError

CORRECTIONS = {"holm": "holm", "bonferroni": "bonf", "none": "none"}
"""Each correction's name, and pingouin's ``multicomp`` method for it."""
CORRECTION_TITLES = {"holm": "Holm-corrected", "bonferroni": "Bonferroni-corrected", "none": "uncorrected"}
SE_UNITS = ("participants", "pooled")
"""``participants``: SD of the participants' means / sqrt(participants); ``pooled``: SD
of every counted trial (workload: every block) / sqrt(their number)."""
DEFAULT_CORRECTION = "holm"
DEFAULT_SE = "participants"


class AnalysisOptionError(StudyError, ValueError):
    """A correction or a standard error's unit that is not one of the known ones."""


@dataclass(frozen=True)
class Options:
    correction: str = DEFAULT_CORRECTION
    """Of the post-hoc and Likert tests' p values over the pairs of a family."""
    se: str = DEFAULT_SE
    """Table II's standard error: over participants, or over the pooled trials."""

    def __post_init__(self) -> None:
        if self.correction not in CORRECTIONS:
            raise AnalysisOptionError(
                f"correction {self.correction!r} is not one of {', '.join(CORRECTIONS)}"
            )
        if self.se not in SE_UNITS:
            raise AnalysisOptionError(f"se {self.se!r} is not one of {', '.join(SE_UNITS)}")
