"""trials.csv's ``counts`` (issue 18, item 17): true exactly for the trials the paper's
Table II counts, as docs/analysis.md defines them: recorded trials (never practice or
a tutorial's free practice) that ended in success or timeout, the latest such attempt
of a step, of a participant who is not excluded. SQLite and PostgreSQL."""

from __future__ import annotations

from sqlmodel import Session

from study.export import frames
from study.participants.enrolment import create_study, exclude
from study.participants.invalidation import invalidate_trial
from study.participants.progress import finish_trial, start_trial
from tests.lab import LAB_CONTACT
from tests.study.test_progress import METRICS, SHORT, SYSTEMS, walk_to


def _run(session, participant, key, outcome):
    trial = start_trial(session, participant, key)
    finish_trial(
        session, trial.id, outcome, METRICS, ticks=1251, reason=None if outcome != "interrupted" else "x"
    )
    return trial.id


def test_counts_is_true_for_the_trials_table_ii_counts_and_for_no_other(engine):
    with Session(engine) as session:
        study, (first, second) = create_study(
            session, SHORT, 2, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=12
        )
        walk_to(session, first, "b1-practice-1")  # its tutorial's free practice: abandoned
        expected = {_run(session, first, "b1-practice-1", "success"): False}  # practice
        expected[_run(session, first, "b1-trial-1", "interrupted")] = False  # run again
        expected[_run(session, first, "b1-trial-1", "timeout")] = True  # at the limit: counts
        walk_to(session, first, "b2-trial-1")
        invalid = _run(session, first, "b2-trial-1", "success")
        invalidate_trial(session, invalid, "the participant was called away", actor="cli:tester")
        expected[invalid] = False
        expected[_run(session, first, "b2-trial-1", "success")] = True  # the step's latest attempt
        walk_to(session, second, "b1-trial-1")
        expected[_run(session, second, "b1-trial-1", "success")] = False  # then excluded
        exclude(session, second, actor="cli:tester")
        trials = frames(session, study.id)["trials"]
    shown = dict(zip(trials["trial_id"], trials["counts"], strict=True))
    free = trials.loc[trials["kind"] == "free", "trial_id"]
    assert len(free) == 3
    assert not any(shown[trial] for trial in free)
    assert {trial: shown[trial] for trial in expected} == expected
    assert str(trials["counts"].dtype) == "boolean"
