"""App instances on one study database (server/instances/): names, registration and
heartbeats, and two instances' trial runners sharing a participant's trials.

Two instances at once run on PostgreSQL only: SQLite is one server's (its file lock).
"""

from __future__ import annotations

import contextlib
import threading
import time
from datetime import timedelta

import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlmodel import Session, col, select

from server.instances.names import check_name, routed, split
from server.instances.registry import InstanceRegistry
from server.instances.signing import key_check, signing_key, trial_session_token
from server.settings import Settings
from server.trials.runner import ABANDONED, RunsElsewhere, instance_gone
from server.webapp.app import create_app
from study.storage.database import DatabaseError, make_engine
from study.storage.tables import Instance, Trial, utc_now
from tests import databases
from tests.server.admin import log_in, make_account
from tests.server.test_spectate import participant_at_trial
from tests.server.test_trial_runner import GRACE_S, _participant, _records, _stick, _trial, running_trials
from tests.waiting import until

KEY = b"the key both instances share"
EXPIRY_S = 3.0
LIVE_EXPIRY_S = 60.0


@pytest.fixture
def postgresql_engine(request):
    """An engine on a PostgreSQL database of this test's own, at head."""
    name = databases.unique_name()
    url = databases.create_postgresql_database(name, template=request.getfixturevalue("postgresql_template"))
    engine = make_engine(url)
    yield engine
    engine.dispose()
    databases.drop_postgresql_database_later(name)


def _settings(engine, name, expiry_s=EXPIRY_S, **more):
    url = engine.url.render_as_string(hide_password=False)
    return Settings(
        viewer=False,
        max_sessions=3,
        database_url=url,
        instance=name,
        trial_reconnect_grace_s=GRACE_S,
        instance_heartbeat_s=expiry_s / 3,
        instance_expiry_s=expiry_s,
        **more,
    )


def _served(engine, name):
    """The settings of an app that serves, for tests of where requests go rather than of
    how a gone instance is found: an expiry that a loaded machine's late heartbeat (its
    event loop starved for seconds) does not reach."""
    return _settings(engine, name, expiry_s=LIVE_EXPIRY_S, secret_key=KEY.decode())


def _registered(engine, name, key=KEY):
    here = InstanceRegistry(engine, name, key, expiry_s=EXPIRY_S)
    here.register()
    return here


def _age(engine, name, seconds=3600.0):
    """The instance's heartbeat as if it had stopped ``seconds`` ago (a killed instance)."""
    with Session(engine) as db, db.begin():
        db.execute(
            sa.update(Instance)
            .where(col(Instance.name) == name)
            .values(heartbeat_at=utc_now() - timedelta(seconds=seconds))
        )


@contextlib.contextmanager
def _syncing(trials, here):
    """The instance's heartbeat as the app runs it: beat, then sync, every 0.1 s."""
    done = threading.Event()

    def beat():
        while not done.wait(0.1):
            here.beat()
            trials.sync()

    beating = threading.Thread(target=beat, daemon=True)
    beating.start()
    try:
        yield
    finally:
        done.set()
        beating.join()


# ---- names and tokens ------------------------------------------------------------


@pytest.mark.parametrize("name", ["a", "app-1", "3f2a9c1d0b7e", "x" * 63])
def test_a_dns_label_is_an_instance_name(name):
    assert check_name(name) == name
    assert split(routed(name, "secret_-part")) == (name, "secret_-part")


@pytest.mark.parametrize("name", ["", "App", "-a", "a-", "a.b", "a_b", "x" * 64, "é"])
def test_what_is_not_a_dns_label_is_refused(name):
    with pytest.raises(ValueError, match="DNS label"):
        check_name(name)


@pytest.mark.parametrize("key", ["no-dot", ".no-owner", "Bad.owner", "owner.", "a_b.c"])
def test_a_key_without_a_valid_owner_names_none(key):
    assert split(key) is None


def test_a_trials_session_token_names_its_owner_and_only_the_key_makes_it():
    token = trial_session_token("alpha", KEY, 7)
    owner, secret = split(token)
    assert owner == "alpha"
    assert len(secret) == 22, "128 bits in URL-safe base64"
    assert trial_session_token("alpha", KEY, 7) == token, "any instance with the key makes the same"
    others = {trial_session_token("alpha", KEY, 8), trial_session_token("alpha", b"another key", 7)}
    assert token not in others
    assert split(trial_session_token("beta", KEY, 7))[1] == secret, "the owner routes; the key signs"
    assert key_check(KEY) != key_check(b"another key")


def test_an_instance_name_in_the_settings_is_checked():
    with pytest.raises(ValueError, match="DNS label"):
        Settings(instance="Not_a_label")
    with pytest.raises(ValueError, match="three heartbeats"):
        Settings(instance_heartbeat_s=5.0, instance_expiry_s=10.0)


# ---- registration ----------------------------------------------------------------


def test_an_instance_restarted_after_a_kill_takes_its_name_back_at_once(engine):
    first = _registered(engine, "alpha")
    first._held.close()  # killed: its lock is released by the process's end, its row stays
    second = _registered(engine, "alpha")
    with Session(engine) as db:
        row = db.get(Instance, "alpha")
        assert row.run == second.run != first.run
        assert second.alive(db) == {"alpha"}
    second.close()
    with Session(engine) as db:
        assert db.get(Instance, "alpha") is None, "a stopped instance is gone at once"


def test_an_instance_whose_heartbeat_expired_is_not_alive_and_is_forgotten(engine):
    here = _registered(engine, "alpha")
    with Session(engine) as db, db.begin():
        db.add(Instance(name="gone", run="r", key_check=key_check(KEY)))
    with Session(engine) as db:
        assert here.alive(db) == {"alpha", "gone"}
    _age(engine, "gone", seconds=EXPIRY_S + 1.0)
    with Session(engine) as db:
        assert here.alive(db) == {"alpha"}
        assert not here.is_alive(db, "gone")
    with Session(engine) as db, db.begin():
        here.forget_gone(db)
    with Session(engine) as db:
        assert db.exec(select(Instance.name)).all() == ["alpha"]
    here.close()


def test_a_beat_after_the_registration_lapsed_writes_it_again(engine):
    here = _registered(engine, "alpha")
    with Session(engine) as db, db.begin():
        db.execute(sa.delete(Instance))  # deemed gone while it stalled
    here.beat()
    with Session(engine) as db:
        assert db.get(Instance, "alpha").run == here.run
    here.close()


def test_two_instances_of_one_name_never_run_at_once(postgresql_engine):
    first = _registered(postgresql_engine, "alpha")
    with pytest.raises(DatabaseError, match="named 'alpha' runs on this study database already"):
        _registered(postgresql_engine, "alpha")
    other = _registered(postgresql_engine, "beta")
    with Session(postgresql_engine) as db:
        assert first.alive(db) == {"alpha", "beta"}
    first.close()
    other.close()


def test_an_instance_with_another_secret_key_is_refused_while_one_with_the_key_lives(postgresql_engine):
    first = _registered(postgresql_engine, "alpha")
    with pytest.raises(DatabaseError, match="'alpha' serves this study database with another secret key"):
        _registered(postgresql_engine, "beta", key=b"not the shared key")
    _age(postgresql_engine, "alpha")
    _registered(postgresql_engine, "beta", key=b"not the shared key").close()  # alpha is gone
    first.close()


# ---- two instances' trials -------------------------------------------------------


@pytest.fixture
def two(postgresql_engine):
    """The trial runners of instances alpha and beta on one PostgreSQL database."""
    engine = postgresql_engine
    with (
        running_trials(engine, _settings(engine, "alpha"), KEY) as alpha,
        running_trials(engine, _settings(engine, "beta"), KEY) as beta,
    ):
        yield engine, alpha, beta


def test_a_start_on_another_instance_is_sent_to_the_trial_that_runs(two):
    engine, alpha, beta = two
    token = _participant(engine)
    session = alpha.start(token, "b1-trial-1")
    trial_id = session.trial.trial_id
    with pytest.raises(RunsElsewhere) as elsewhere:
        beta.start(token, "b1-trial-1")
    assert (elsewhere.value.trial_id, elsewhere.value.owner) == (trial_id, "alpha")
    assert elsewhere.value.token == session.token, "the page connects to alpha's session"
    assert beta._sessions.running() == [], "beta opened no session"
    assert beta.interrupt_left_running() == 0, "a starting instance spares a live one's trials"
    assert _trial(engine, trial_id).outcome == "running"
    assert _trial(engine, trial_id).instance == "alpha"
    with Session(engine) as db:
        running = db.get(Trial, trial_id)
    assert beta.session_token(running) == session.token
    assert beta.runs(running)


def test_an_end_asked_on_another_instance_is_made_by_the_owner_with_the_whole_log(two):
    """A tutorial's Continue (or an experimenter's withdrawal) that reached beta ends the
    free practice alpha runs: alpha stores it, with every tick its session recorded."""
    engine, alpha, beta = two
    token = _participant(engine, tutorial=True)
    session = alpha.start(token, "b1-tutorial")
    trial_id = session.trial.trial_id
    with _syncing(alpha, alpha._here), _stick(session, x=0.5):
        until(lambda: len(_records(engine, trial_id)) >= 30, timeout_s=10.0)
        beta.abandon(token)
    trial = _trial(engine, trial_id)
    assert (trial.outcome, trial.outcome_reason) == ("abandoned", ABANDONED)
    assert trial.ticks == len(_records(engine, trial_id)) >= 30
    assert session.ended, "the owner closed its session"
    assert alpha.live(token) is None


def test_the_trials_of_an_instance_that_is_gone_are_interrupted_and_run_again_elsewhere(two):
    engine, alpha, beta = two
    token = _participant(engine)
    session = alpha.start(token, "b1-trial-1")
    first = session.trial.trial_id
    with _stick(session, x=0.5):  # its page drives it: batches are recorded
        until(lambda: len(_records(engine, first)) >= 20, timeout_s=10.0)
        _age(engine, "alpha")  # alpha stopped answering: no heartbeat for an hour
        beta._here.beat()
        beta.sync()
        assert _trial(engine, first).outcome == "running", (
            "an instance that has not beaten for a whole expiry itself judges none gone:"
            " the database may have been away, and every heartbeat is old for that"
        )
        with pytest.raises(RunsElsewhere):  # nor takes the participant from it
            beta.start(token, "b1-trial-1")
        beta._here._beating_since -= EXPIRY_S  # beta has beaten without a miss for an expiry
        beta.sync()
        trial = until(lambda: (t := _trial(engine, first)).outcome != "running" and t, timeout_s=10.0)
        assert (trial.outcome, trial.outcome_reason) == ("interrupted", instance_gone("alpha"))
        time.sleep(1.0)  # alpha's session goes on recording until alpha looks again
    assert len(_records(engine, first)) == _trial(engine, first).ticks, "no batch after its end"
    refused = [batch for batch in alpha._recorder.failed if batch.trial_id == first]
    assert refused, "alpha's later batches were kept, not stored in a trial another ended"
    again = beta.start(token, "b1-trial-1")
    retried = _trial(engine, again.trial.trial_id)
    assert (retried.attempt, retried.instance, retried.outcome) == (2, "beta", "running")
    alpha._here.beat()  # alpha comes back from its stall: it sees its trial ended elsewhere
    alpha.sync()
    until(lambda: session.ended, timeout_s=5.0)
    assert _trial(engine, first).outcome_reason == instance_gone("alpha"), "the first end stays"
    with pytest.raises(RunsElsewhere):
        alpha.start(token, "b1-trial-1")


def test_a_blank_secret_key_is_no_key(caplog):
    """.env.example's empty line in development: a random key of the process, not b""."""
    keys = {signing_key(Settings(secret_key=blank)) for blank in ("", "   ", "")}
    assert len(keys) == 3
    assert all(len(key) == 32 for key in keys)
    assert "no POINTANDGO_SECRET_KEY" in caplog.text


def test_the_participants_api_on_either_instance_gives_the_owners_addresses(postgresql_engine):
    engine = postgresql_engine
    token = _participant(engine)
    with (
        TestClient(create_app(_served(engine, "alpha"))) as alpha,
        TestClient(create_app(_served(engine, "beta"))) as beta,
    ):
        started = alpha.post(f"/api/p/{token}/trial").json()
        joined = beta.post(f"/api/p/{token}/trial").json()
        assert joined == started
        assert started["input_url"].startswith("/ws/sessions/alpha.")
        assert beta.get(f"/api/p/{token}/trial").json()["live"] is True
        assert started["input_url"] in beta.get(f"/p/{token}").text, "the trial's page, from beta"
        assert beta.get("/healthz").json() == {"status": "ok", "instance": "beta"}
    assert _trial(engine, started["trial"]).outcome == "interrupted", (
        "alpha interrupted its trial as it stopped"
    )


def test_a_spectator_is_sent_to_the_instance_that_runs_the_trial(postgresql_engine):
    """The spectate page, from either instance, addresses the owner; the HUD on another
    instance says the trial has moved (the page then loads again, and names the owner)."""
    engine = postgresql_engine
    account = make_account(engine)
    study_id, participant_id, code, token = participant_at_trial(engine)
    with (
        TestClient(create_app(_served(engine, "alpha"))) as alpha,
        TestClient(create_app(_served(engine, "beta"))) as beta,
    ):
        for client in (alpha, beta):
            assert log_in(client, account.name, account.password).status_code == 303
        assert alpha.post(f"/api/p/{token}/trial").status_code == 200
        for client in (alpha, beta):
            page = client.get(f"/admin/studies/{study_id}/participants/{code}/spectate")
            assert f'data-hud-url="/api/admin/spectate/alpha.{participant_id}"' in page.text
        owner = alpha.get(f"/api/admin/spectate/alpha.{participant_id}").json()
        assert (owner["live"], owner["moved"]) == (True, False)
        elsewhere = beta.get(f"/api/admin/spectate/beta.{participant_id}").json()
        assert (elsewhere["live"], elsewhere["moved"]) == (False, True)
        assert beta.get(f"/api/admin/spectate/{participant_id}").status_code == 404, "no owner named"
