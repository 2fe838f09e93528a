"""What the bot tests share: a shortened study (the docs' quick pilot, made shorter),
a bot on a participant's link, a recorded trial found running.

`check_a_whole_study`: `pointandgo bot` does a shortened study (the cabinet, each of
the user study's systems) against a real `pointandgo serve` on PostgreSQL, the bot
killed once and the server once (during its trial and another bot's); the database
then holds exactly what the bot did: each step's answers, each trial with the outcome
the bot saw and a whole tick log, the ranking it gave. (test_pilot.py checks the same
of a pilot's bots on SQLite.)"""

import json
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import psutil
import pytest
import sqlalchemy as sa
from sqlmodel import Session, select

from controllers import SYSTEM_NAMES
from server.background import running_server
from server.trials.runner import SERVER_RESTARTED
from study.participants.enrolment import create_study
from study.protocol.presets import Preset, load_preset_file
from study.storage.database import make_engine
from study.storage.tables import Participant, Ranking, Response, TickBatch, Trial
from study.ticklog import decode_batch
from tests.lab import LAB_CONTACT
from tests.waiting import GONE_WITHIN_S, all_gone, until

TIME_LIMIT_S = 22.0
"""Each trial's limit: a trial the bot does not finish ends by then. Its Cartesian trial
of the cabinet succeeds in about 16 s (at --speed 3: docs/bot.md)."""
CONTROL_DT_S = 0.01
QUICK_PILOT = Path(__file__).parents[2] / "docs" / "examples" / "quick-pilot.toml"
"""The docs' quick pilot: the cabinet, Cartesian, Point and Go and SCL, a tutorial each,
one recorded trial each, TLX and Likert after each block, the ranking."""


def make_participants(
    database_url: str,
    count: int = 1,
    systems: list[str] | None = None,
    limit_s: float = TIME_LIMIT_S,
    scene: str = "cabinet",
    practice: int = 0,
) -> list[str]:
    """The tokens of ``count`` participants of a new study: the quick pilot, with only
    ``systems`` (default: its three; with one, no ranking), trials of ``limit_s``, the
    task of ``scene`` and ``practice`` practice trials before each block's recorded one."""
    protocol = load_preset_file(QUICK_PILOT).protocol()
    protocol["settings"] = {**protocol["settings"], "trial_time_limit_s": limit_s}
    protocol["practice_trials"] = practice
    protocol["tasks"] = [{"scene": scene}]
    if systems is not None:
        protocol["systems"] = [s for s in protocol["systems"] if s["name"] in systems]
    if len(protocol["systems"]) < 2:
        protocol["final"] = None  # nothing to rank
    engine = make_engine(database_url)
    with Session(engine) as session:
        _, enrolled = create_study(
            session,
            Preset.from_protocol(protocol),
            count,
            contact=LAB_CONTACT,
            known_systems=SYSTEM_NAMES,
            seed=11,
        )
        tokens = [participant.token for participant in enrolled]
    engine.dispose()
    return tokens


def assert_every_tick_stored(session: Session, trial: Trial) -> None:
    """The ended ``trial``'s batches hold every tick from its start to its end, none missing:
    as many as its row says, and as its time at 100 Hz makes (counting the first)."""
    stored = session.exec(select(sa.func.sum(TickBatch.n_ticks)).where(TickBatch.trial_id == trial.id)).one()
    assert stored == trial.ticks == round(trial.completion_time_s / CONTROL_DT_S) + 1, (stored, trial)


def start_bot(url: str, token: str, *, view: bool = True, speed: float = 3.0) -> subprocess.Popen:
    """`pointandgo bot --json` on the participant's link, in a process of its own."""
    command = [sys.executable, "-m", "server.cli", "bot", f"{url}/p/{token}", "--json"]
    command += ["--seed", "3", "--speed", str(speed), *(["--view"] if view else [])]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


KILL_AFTER_S = 4.0
"""The server is killed this long after the last of the trials' first batches of ticks
is stored [s]."""
LOSS_BOUND_S = 1.0
"""Issue 9's bound: at most the last second of an interrupted trial's ticks is lost."""
SLOWEST_RTF = 0.8
"""The trial's clock runs at least this fast on a loaded test machine: the time it has
reached when killed is taken as no less than this times the wall time from its first
batch seen to the kill (test_durability.py bounds the loss exactly, from the HUD)."""


def _stored(engine, trial_id: int) -> list[TickBatch]:
    with Session(engine) as session:
        batches = select(TickBatch).where(TickBatch.trial_id == trial_id).order_by(TickBatch.seq)
        return list(session.exec(batches))


def _in_first_recorded_trial(database_url: str, token: str) -> tuple[int, float]:
    """Once the participant's first recorded trial has a batch of ticks stored: its id,
    and the least simulated time it has reached now [s] (its latest stored tick's)."""
    engine = make_engine(database_url)
    with Session(engine) as session:
        participant = session.exec(select(Participant).where(Participant.token == token)).one()

    def first_batch() -> tuple[int, float] | None:
        with Session(engine) as session:
            query = select(Trial).where(Trial.participant_id == participant.id, Trial.kind == "recorded")
            trial = session.exec(query).first()
        if trial is None or trial.id is None:
            return None
        batches = _stored(engine, trial.id)
        return (trial.id, batches[-1].t_last) if batches else None

    found = until(first_batch, timeout_s=60.0, poll_s=0.05)
    engine.dispose()
    return found


def _kill_the_server(url: str) -> None:
    """SIGKILL the server at ``url``; its fork server and its sessions (each with its 3D
    view: a viser server, its threads and a port) see their pipes close and exit."""
    port = url.rsplit(":", 1)[1]
    (server,) = (p for p in psutil.Process().children() if port in p.cmdline() and "serve" in p.cmdline())
    processes = server.children(recursive=True)
    assert len(processes) >= 3, "the server had its fork server and both trials' sessions"
    server.send_signal(signal.SIGKILL)
    server.wait(timeout=10)
    until(lambda: all_gone(processes), timeout_s=GONE_WITHIN_S)


def _check_interrupted(database_url: str, trial_id: int, at_kill_s: float) -> None:
    engine = make_engine(database_url)
    with Session(engine) as session:
        interrupted = session.get(Trial, trial_id)
        assert interrupted is not None
        assert (interrupted.outcome, interrupted.outcome_reason) == ("interrupted", SERVER_RESTARTED)
        again = session.exec(
            select(Trial).where(Trial.participant_id == interrupted.participant_id, Trial.attempt == 2)
        ).one()
        assert (again.step_key, again.kind) == (interrupted.step_key, "recorded")
    batches = _stored(engine, trial_id)
    engine.dispose()
    records = [record for batch in batches for record in decode_batch(batch.data)]
    assert [record["tick"] for record in records] == list(range(len(records))), "no tick lost in between"
    assert records[-1]["t"] >= at_kill_s - LOSS_BOUND_S, "at most the last second is lost"


def in_recorded_trial(url: str, token: str) -> bool:
    """Whether the participant's page would find a recorded trial of theirs running."""
    try:
        with urllib.request.urlopen(f"{url}/api/p/{token}/trial", timeout=30) as answer:
            running = json.loads(answer.read())
    except urllib.error.HTTPError:  # 404: none runs
        return False
    return running["kind"] == "recorded" and running["live"]


def _current_step(url: str, token: str) -> str:
    with urllib.request.urlopen(f"{url}/api/p/{token}", timeout=30) as answer:
        return json.loads(answer.read())["step"]["key"]


def check_a_whole_study(database_url: str, tmp_path) -> None:
    """Two bots, each on a participant's link, stopped and started again on it: each
    goes on from the step its participant is at, as a person reopening it would. The
    first bot (the shortened study) is killed after its first tutorial. Then the server
    is SIGKILLed a few seconds into both bots' recorded trials (the second bot's study
    has Point and Go only, which it does not finish within the limit) and started
    again: each trial is interrupted with at most its last second of ticks missing, and
    runs again as its participant's next attempt."""
    (token,) = make_participants(database_url)
    (other,) = make_participants(database_url, systems=["png"])
    log = tmp_path / "server.log"
    environment = {"POINTANDGO_DATABASE_URL": database_url}
    lines: list[dict] = []
    with running_server(log=log, environment=environment) as url:
        first = start_bot(url, token)
        assert first.stdout is not None
        for text in first.stdout:
            lines.append(json.loads(text))
            if lines[-1].get("step") == "b1-tutorial" and "answers" in lines[-1]:
                break
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=30)
        resumed_at = _current_step(url, token)
        bots = [start_bot(url, other)]
        seen = {other: (*_in_first_recorded_trial(database_url, other), time.monotonic())}
        bots.append(start_bot(url, token))
        seen[token] = (*_in_first_recorded_trial(database_url, token), time.monotonic())
        time.sleep(KILL_AFTER_S)
        killed_at = time.monotonic()
        _kill_the_server(url)
        outs = [bot.communicate(timeout=60)[0] for bot in bots]
        assert [bot.returncode for bot in bots] == [1, 1], "a bot stops, saying why, when its server is gone"
        lines += [json.loads(line) for line in outs[1].splitlines()]
    with running_server(log=tmp_path / "restarted.log", environment=environment) as url:
        bots = [start_bot(url, token), start_bot(url, other)]
        (out, err), (other_out, other_err) = (bot.communicate(timeout=600) for bot in bots)
    for trial_id, t_seen, seen_at in seen.values():
        _check_interrupted(database_url, trial_id, t_seen + SLOWEST_RTF * (killed_at - seen_at))
    assert [bot.returncode for bot in bots] == [0, 0], (err + other_err)[-2000:]
    assert json.loads(other_out.splitlines()[-1])["status"] == "finished"
    again = [json.loads(line) for line in out.splitlines()]
    assert again[0]["step"] == resumed_at == "b1-trial-1"
    assert not {line.get("step") for line in again if "answers" in line} & {
        line.get("step") for line in lines if "answers" in line
    }
    lines += again
    assert {key: lines[-1][key] for key in ("status", "code")} == {"status": "finished", "code": "P01"}
    assert "Traceback" not in log.read_text() + (tmp_path / "restarted.log").read_text()

    engine = make_engine(database_url)
    with Session(engine) as session:
        participant = session.exec(select(Participant).where(Participant.token == token)).one()
        labels = {f"System {chr(65 + i)}": name for i, name in enumerate(participant.system_order)}
        # the systems, as the bot found them out in each tutorial's free practice (and, for
        # the one whose tutorial the killed bot had done, at its trial's start)
        found = {line["system_label"]: line["system"] for line in lines if line.get("outcome") == "tried"}
        assert found == labels
        answered = {line["step"]: line["answers"] for line in lines if "answers" in line}
        about = answered["about-you"]
        for field, value in about.items():
            assert getattr(participant, field) == value
        responses = session.exec(select(Response).where(Response.participant_id == participant.id)).all()
        assert {r.step_key: r.answers for r in responses} == {
            key: answers
            for key, answers in answered.items()
            if key == "about-you" or key.endswith(("-tlx", "-likert"))
        }
        (ranking,) = session.exec(select(Ranking).where(Ranking.participant_id == participant.id)).all()
        assert ranking.systems == [labels[label] for label in answered["ranking"]["order"]]

        trials = {t.id: t for t in session.exec(select(Trial).where(Trial.participant_id == participant.id))}
        driven = [line for line in lines if "trial" in line and line.get("outcome") != "tried"]
        probed = [line for line in lines if line.get("outcome") == "tried" and line["kind"] == "trial"]
        assert {line["system_label"] for line in probed} == {"System A"}  # by each bot after the tutorial
        assert len(driven) == 3, [{k: line.get(k) for k in ("step", "trial", "outcome")} for line in driven]
        for line in driven:
            trial = trials[line["trial"]]
            assert trial.kind == "recorded"
            assert trial.outcome == line["outcome"] in ("success", "timeout"), (trial.outcome, line)
            assert trial.mode_switches == line["hud"]["mode_switches"]
            assert_every_tick_stored(session, trial)
            if trial.outcome == "timeout":
                assert trial.completion_time_s == pytest.approx(TIME_LIMIT_S)
        # it drives: the cabinet is opened with Cartesian, within the limit
        recorded = [t for t in trials.values() if t.kind == "recorded" and t.outcome != "interrupted"]
        (cartesian,) = [trial for trial in recorded if trial.system == "cartesian"]
        assert cartesian.outcome == "success"
        assert cartesian.completion_time_s < TIME_LIMIT_S
        # the free practices ended when the bot went on, each once
        practices = [t for t in trials.values() if t.kind == "free"]
        assert sorted(t.outcome for t in practices) == ["abandoned"] * 3
    engine.dispose()
