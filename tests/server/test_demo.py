"""The demo study: simulated participants through the real flow, with logs whose stored
metrics are those of the log, in the states it says, plausible as the paper, and the
same again from the same seed."""

from __future__ import annotations

import re
from collections import defaultdict
from statistics import mean

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session, col, func, select

from server.demo.demo_study import DemoError, make_demo_study
from server.demo.profiles import CONDITIONS
from server.settings import Settings
from server.webapp.app import create_app
from study.metrics import trial_metrics
from study.participants.progress import participant_plan, view
from study.protocol.questionnaires import validate_likert, validate_tlx
from study.storage.database import make_engine
from study.storage.tables import (
    AuditEntry,
    Participant,
    Ranking,
    Response,
    Study,
    TickBatch,
    Trial,
    TrialEvent,
)
from study.ticklog import TICK_FIELDS, records_of
from tests import databases
from tests.server.admin import log_in, make_account

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

CONTROL_DT_S = 0.01


def _demo(sqlite_template, tmp_path_factory, **kwargs):
    url = databases.copy_sqlite(sqlite_template, tmp_path_factory.mktemp("demo") / "demo.db")
    engine = make_engine(url)
    return engine, make_demo_study(engine, **kwargs)


_LOGS: dict[tuple[str, int], dict[int, tuple[Trial, list[dict]]]] = {}


def _logs(engine, study_id) -> dict[int, tuple[Trial, list[dict]]]:
    """Every trial of the study with its stored log, read once per demo (a demo is
    hundreds of thousands of ticks)."""
    key = (str(engine.url), study_id)
    if key not in _LOGS:
        with Session(engine) as db:
            _LOGS[key] = {trial.id: (trial, _log(db, trial)) for trial in _trials(db, study_id)}
    return _LOGS[key]


@pytest.fixture(scope="module")
def user_demo(sqlite_template, tmp_path_factory):
    """The paper's user study with the fewest participants: one of each state."""
    engine, made = _demo(sqlite_template, tmp_path_factory, participants=4, seed=11)
    yield engine, made
    engine.dispose()


ROTATION_DEMO = {"preset": "paper-rotation-study", "participants": 5, "seed": 5}


@pytest.fixture(scope="module")
def rotation_demo(sqlite_template, tmp_path_factory):
    """The rotation ablation (three systems, short trials) with two who finish, walked
    by two processes side by side."""
    engine, made = _demo(sqlite_template, tmp_path_factory, **ROTATION_DEMO, workers=2)
    assert made.processes == 2
    yield engine, made
    engine.dispose()


@pytest.fixture(params=["user_demo", "rotation_demo"])
def demo(request):
    return request.getfixturevalue(request.param)


def _participants(db: Session, study_id: int) -> dict[str, Participant]:
    rows = db.exec(select(Participant).where(col(Participant.study_id) == study_id)).all()
    return {row.code: row for row in rows}


def _trials(db: Session, study_id: int) -> list[Trial]:
    ids = select(Participant.id).where(col(Participant.study_id) == study_id)
    return list(db.exec(select(Trial).where(col(Trial.participant_id).in_(ids)).order_by(col(Trial.id))))


def _log(db: Session, trial: Trial) -> list[dict]:
    return records_of(db.exec(select(TickBatch).where(col(TickBatch.trial_id) == trial.id)).all())


def test_the_study_is_marked_demo_and_its_making_audited_as_demo_study(user_demo):
    engine, made = user_demo
    with Session(engine) as db:
        study = db.get(Study, made.study_id)
        assert study is not None
        assert study.demo is True
        entries = db.exec(select(AuditEntry).where(col(AuditEntry.study_id) == made.study_id)).all()
    actions = {(entry.actor, entry.action, entry.participant_code) for entry in entries}
    withdrawn = next(code for code, state in made.states.items() if state == "withdrawn")
    assert ("demo-study", "study.create", None) in actions
    assert ("demo-study", "participant.withdraw", withdrawn) in actions
    created = next(entry for entry in entries if entry.action == "study.create")
    assert created.after is not None
    assert created.after["demo"] is True  # the flag was set in the study's own transaction


def test_participants_are_in_the_states_it_says(demo):
    engine, made = demo
    with Session(engine) as db:
        rows = _participants(db, made.study_id)
        assert sorted(made.states.values()).count("finished") == len(rows) - 3
        for code, state in made.states.items():
            participant = rows[code]
            trials = db.exec(select(Trial).where(col(Trial.participant_id) == participant.id)).all()
            assert all(trial.outcome != "running" for trial in trials)  # nothing left for a server to run
            if state == "finished":
                assert participant.status == "finished"
                assert view(db, participant)["step"]["kind"] == "finish"
            elif state == "withdrawn":
                assert participant.status == "withdrawn"
                assert 0 < participant.step < len(participant_plan(db, participant)) - 1
            elif state == "part way":
                assert participant.status == "active"
                page = view(db, participant)
                assert page["step"]["trial_kind"] == "recorded"
                assert page["trial"]["outcome"] == "interrupted"  # "start it again"
                assert page["trial"]["attempt"] == 1
            else:
                assert state == "not started"
                assert (participant.status, participant.step, trials) == ("enrolled", 0, [])


def test_every_step_of_a_finished_participant_was_done_by_the_flow(demo):
    """What complete_step and finish_trial store for each step, and nothing else."""
    engine, made = demo
    with Session(engine) as db:
        rows = _participants(db, made.study_id)
        for code in (code for code, state in made.states.items() if state == "finished"):
            participant = rows[code]
            plan = participant_plan(db, participant)
            responses = {
                r.step_key: r
                for r in db.exec(select(Response).where(col(Response.participant_id) == participant.id))
            }
            rankings = {
                r.step_key: r
                for r in db.exec(select(Ranking).where(col(Ranking.participant_id) == participant.id))
            }
            trials = db.exec(select(Trial).where(col(Trial.participant_id) == participant.id)).all()
            assert participant.consented_at is not None
            for step in plan:
                done = [t for t in trials if t.step_key == step.key]
                if step.kind == "trial":
                    assert [t.outcome for t in done] in (["success"], ["timeout"]), step.key
                elif step.kind == "tutorial":
                    assert [(t.kind, t.outcome) for t in done] == [("free", "abandoned")], step.key
                elif step.kind == "tlx":
                    assert validate_tlx(responses[step.key].answers) == responses[step.key].answers
                elif step.kind == "likert":
                    assert validate_likert(responses[step.key].answers) == responses[step.key].answers
                elif step.kind in ("ranking", "preference"):
                    assert set(rankings[step.key].systems) <= set(participant.system_order)
                elif step.kind == "about_you":
                    assert step.key in responses
            assert set(responses) | set(rankings) <= {step.key for step in plan}


def test_every_trials_stored_metrics_are_those_of_its_stored_log(demo):
    engine, made = demo
    logs = _logs(engine, made.study_id)
    assert logs
    for trial, records in logs.values():
        expected = trial_metrics(records, pause_threshold_s=trial.settings["pause_threshold_s"])
        stored = (
            trial.completion_time_s,
            trial.mode_switches,
            trial.pauses,
            trial.path_length_m,
            trial.time_in_mode_s,
        )
        assert stored == (
            expected.completion_time_s,
            expected.mode_switches,
            expected.pauses,
            expected.path_length_m,
            expected.time_in_mode_s,
        ), trial.step_key
        assert trial.ticks == len(records)


def test_every_log_is_a_whole_trial_at_the_control_period_with_its_events(demo):
    engine, made = demo
    with Session(engine) as db:
        for trial, records in _logs(engine, made.study_id).values():
            assert all(set(TICK_FIELDS) <= set(record) for record in records)
            assert [record["tick"] for record in records] == list(range(len(records)))
            assert np.allclose(np.diff([record["t"] for record in records]), CONTROL_DT_S)
            successes = [record["tick"] for record in records if record["success"]]
            assert successes == ([len(records) - 1] if trial.outcome == "success" else [])
            events = db.exec(
                select(TrialEvent).where(col(TrialEvent.trial_id) == trial.id).order_by(col(TrialEvent.id))
            ).all()
            kinds = [event.kind for event in events]
            assert (kinds[0], events[0].tick) == ("start", 0)
            assert kinds.count("mode_switch") == trial.mode_switches
            if trial.outcome in ("success", "timeout", "interrupted"):
                assert (kinds[-1], events[-1].tick) == (trial.outcome, len(records) - 1)


def test_a_timed_out_trial_runs_to_the_time_limit_and_there_are_a_few(demo):
    engine, made = demo
    with Session(engine) as db:
        recorded = [trial for trial in _trials(db, made.study_id) if trial.kind == "recorded"]
    timeouts = [trial for trial in recorded if trial.outcome == "timeout"]
    assert 1 <= len(timeouts) <= max(1, len(recorded) // 10)
    for trial in timeouts:
        assert trial.completion_time_s == pytest.approx(trial.settings["time_limit_s"])


def test_the_pinch_path_is_smooth_and_within_the_speed_cap(demo):
    engine, made = demo
    for trial, records in _logs(engine, made.study_id).values():
        pinch = np.array([record["pinch_pos"] for record in records])
        speed_m_s = np.linalg.norm(np.diff(pinch, axis=0), axis=1) / CONTROL_DT_S
        assert speed_m_s.max() <= trial.settings["linear_speed_m_s"] * 1.01, (trial.step_key, trial.system)
        acceleration = np.abs(np.diff(speed_m_s)) / CONTROL_DT_S
        assert acceleration.max() < 5.0, (trial.step_key, trial.system, trial.task)  # [m/s²]: no jumps


def _mean_times(engine, study_id) -> dict[tuple[str, str], float]:
    by_condition = defaultdict(list)
    with Session(engine) as db:
        for trial in _trials(db, study_id):
            if trial.kind == "recorded" and trial.outcome == "success":
                by_condition[(trial.system, trial.task)].append(trial.completion_time_s)
    return {key: mean(times) for key, times in by_condition.items()}


def test_the_systems_mean_times_are_ordered_as_the_papers(demo):
    engine, made = demo
    with Session(engine) as db:
        preset = db.get(Study, made.study_id).preset
    paper = CONDITIONS[preset]
    ours = _mean_times(engine, made.study_id)
    systems = sorted({system for system, _ in ours})
    by_system = {s: mean(t for (system, _), t in ours.items() if system == s) for s in systems}
    paper_by_system = {s: mean(c.time_s for (system, _), c in paper.items() if system == s) for s in systems}
    assert sorted(systems, key=by_system.get) == sorted(systems, key=paper_by_system.get)


def test_pauses_and_mode_switches_are_the_papers_order_too(user_demo):
    engine, made = user_demo
    counts = defaultdict(lambda: defaultdict(list))
    with Session(engine) as db:
        for trial in _trials(db, made.study_id):
            if trial.kind == "recorded" and trial.outcome == "success":
                counts[trial.system]["pauses"].append(trial.pauses)
                counts[trial.system]["switches"].append(trial.mode_switches)
    assert mean(counts["png"]["pauses"]) < mean(counts["cartesian"]["pauses"])
    assert mean(counts["png"]["switches"]) < mean(counts["cartesian"]["switches"])
    for system, count in counts.items():  # the paper's tens of pauses a trial, not hundreds
        overall = CONDITIONS["paper-user-study"]
        paper = mean(c.pauses for (s, _), c in overall.items() if s == system)
        assert paper / 2 < mean(count["pauses"]) < paper * 2


def _summary(engine, study_id) -> dict:
    """Everything a demo study holds but its ids, tokens and clock times."""
    with Session(engine) as db:
        rows = _participants(db, study_id)
        code_of = {row.id: code for code, row in rows.items()}
        people = {
            code: (
                p.status,
                p.step,
                p.slot,
                p.system_order,
                p.task_order,
                p.age,
                p.gender,
                p.handedness,
                p.dead_zone,
            )
            for code, p in rows.items()
        }
        trials, logs = {}, {}
        for trial in _trials(db, study_id):
            key = (code_of[trial.participant_id], trial.step_key, trial.attempt)
            trials[key] = (
                trial.outcome,
                trial.outcome_reason,
                trial.seed,
                trial.ticks,
                trial.completion_time_s,
                trial.mode_switches,
                trial.pauses,
                trial.path_length_m,
            )
            batches = db.exec(
                select(TickBatch).where(col(TickBatch.trial_id) == trial.id).order_by(col(TickBatch.seq))
            )
            logs[key] = [bytes(batch.data) for batch in batches]
        answers = {
            (code_of[r.participant_id], r.step_key): r.answers
            for r in db.exec(select(Response).where(col(Response.participant_id).in_(list(code_of))))
        }
    return {"participants": people, "trials": trials, "logs": logs, "answers": answers}


def test_the_same_seed_makes_the_same_demo_in_one_process_or_several(rotation_demo):
    """rotation_demo was walked by two processes; the same again in this one process."""
    engine, made = rotation_demo
    again = make_demo_study(engine, **ROTATION_DEMO, workers=1)
    assert again.processes == 1
    assert (made.seed, made.states) == (again.seed, again.states)
    assert _summary(engine, made.study_id) == _summary(engine, again.study_id)


def test_another_seed_makes_another_demo(rotation_demo):
    """The comparison above can fail: a demo like rotation_demo's but for its seed differs."""
    engine, made = rotation_demo
    other = make_demo_study(engine, **(ROTATION_DEMO | {"seed": 6}))
    ours, theirs = _summary(engine, made.study_id), _summary(engine, other.study_id)
    assert ours["participants"].keys() == theirs["participants"].keys()
    assert ours["trials"] != theirs["trials"]
    assert ours["answers"] != theirs["answers"]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"preset": "nope"}, "paper-user-study, paper-rotation-study, paper-translation-study"),
        ({"participants": 3}, "from 4"),
        ({"participants": 41}, "to 40"),
        ({"participants": True}, "a whole number"),
        ({"seed": -1}, "seed: a whole number from 0"),
        ({"name": "   "}, "name: 1 to 200 characters"),
        ({"workers": 0}, "workers: a whole number from 1"),
    ],
)
def test_a_bad_preset_count_or_seed_is_refused_in_words_and_creates_nothing(engine, kwargs, message):
    with pytest.raises(DemoError, match=message):
        make_demo_study(engine, **kwargs)
    with Session(engine) as db:
        assert db.exec(select(func.count()).select_from(Study)).one() == 0
        assert db.exec(select(func.count()).select_from(AuditEntry)).one() == 0


@pytest.fixture(scope="module")
def demo_admin(user_demo):
    """A logged-in experimenter's client on an app on the user study demo's database."""
    engine, made = user_demo
    account = make_account(engine, name="demo-viewer")
    url = engine.url.render_as_string(hide_password=False)
    with TestClient(create_app(Settings(viewer=False, max_sessions=3, database_url=url))) as client:
        assert log_in(client, account.name, account.password).status_code == 303
        yield client, engine, made


def test_the_demo_study_renders_every_admin_page(demo_admin):
    client, engine, made = demo_admin
    study = f"/admin/studies/{made.study_id}"
    part_way = next(code for code, state in made.states.items() if state == "part way")
    with Session(engine) as db:
        one_of_each = {trial.outcome: trial.id for trial in _trials(db, made.study_id)}
    pages = [
        "/admin/",
        "/admin/audit",
        study,
        f"{study}/results",
        f"{study}/participants/{part_way}/spectate",
        "/api/admin/studies",
        f"/api/admin/studies/{made.study_id}/participants",
        *(f"{study}/participants/{code}" for code in made.states),
        *(f"/admin/trials/{trial_id}/replay" for trial_id in one_of_each.values()),
    ]
    for page in pages:
        response = client.get(page)
        assert response.status_code == 200, (page, response.text[:300])
    figures = set(
        re.findall(rf'"({study}/results/[\w-]+\.(?:png|svg))"', client.get(f"{study}/results").text)
    )
    assert figures  # the demo has the data for the results page's plots
    for figure in sorted(figures):
        response = client.get(figure)
        assert response.status_code == 200, figure
        assert response.headers["content-type"].startswith("image/")
