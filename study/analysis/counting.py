"""Which trials Table II counts: the one definition that the analysis selects its
trials by and that the export writes as trials.csv's ``counts`` column.

A trial counts when its participant counts and the trial ran to its end:

- the participant is neither excluded nor has had their data deleted on request
  (withdrawn participants count with what they did);
- the trial is a recorded one (kind ``recorded``: practice and the tutorials' free
  practice never count);
- it ended in ``success`` or ``timeout``: a timeout counts with its logged values,
  its completion time the time limit. Interrupted, abandoned, invalidated and
  running trials do not count (an interrupted or invalidated step runs again as a
  new attempt);
- of several such attempts at one step, the latest.

Whether a counted trial is then in a metric's table depends on the participant
having every cell of that metric (complete cases: :mod:`study.analysis.cells`).
Pure pandas: the export imports it without the analysis's statistics.
"""

from __future__ import annotations

import pandas as pd

COUNTED_KIND = "recorded"
"""The kind of trial that counts: the protocol's recorded trials."""
COUNTED_OUTCOMES = ("success", "timeout")
"""The outcomes of a recorded trial that count: the trial ran to its end."""
LEFT_OUT_COLUMNS = ["participant", "analysis", "reason"]


def eligible(participants: pd.DataFrame) -> tuple[set[str] | None, pd.DataFrame]:
    """The participants who may be analysed and those left out of everything: the
    excluded, and those whose data were deleted on request (whatever of theirs is
    left must not count); ``None`` when the frame lists no participants (anyone with
    data counts)."""
    if participants.empty or "participant" not in participants:
        return None, pd.DataFrame(columns=LEFT_OUT_COLUMNS)
    status = participants.get("status", pd.Series("", index=participants.index))
    deleted = participants.get("data_deleted_at", pd.Series(None, index=participants.index)).notna()
    reasons = pd.Series("", index=participants.index)
    reasons[status == "excluded"] = "excluded by the experimenter"
    reasons[deleted] = "data deleted on request"
    out = reasons != ""
    left_out = pd.DataFrame({"participant": participants.loc[out, "participant"], "analysis": "all",
                             "reason": reasons[out]})  # fmt: skip
    return set(participants.loc[~out, "participant"]), left_out.reset_index(drop=True)


def counts(trials: pd.DataFrame, allowed: set[str] | None = None) -> pd.Series:
    """For each row of ``trials`` (the export's trials frame), whether Table II counts
    it (see the module); ``allowed``: the participants who count (:func:`eligible`),
    None for everyone."""
    if trials.empty or "kind" not in trials:
        return pd.Series(False, index=trials.index, dtype=bool)
    ran = (trials["kind"] == COUNTED_KIND) & trials["outcome"].isin(COUNTED_OUTCOMES)
    if allowed is not None:
        ran &= trials["participant"].isin(allowed)
    ran = ran.fillna(False).astype(bool)
    if "step_key" not in trials or "attempt" not in trials:
        return ran
    attempts = trials[ran].sort_values("attempt", kind="stable")
    latest = attempts.drop_duplicates(["participant", "step_key"], keep="last").index
    return pd.Series(trials.index.isin(latest), index=trials.index, dtype=bool)


def counted_trials(trials: pd.DataFrame, allowed: set[str] | None = None) -> pd.DataFrame:
    """The rows of ``trials`` that Table II counts (:func:`counts`)."""
    return trials[counts(trials, allowed)]
