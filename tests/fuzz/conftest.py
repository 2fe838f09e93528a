"""The fuzz tests' lab, on the test's own database (SQLite and PostgreSQL): a study whose
participants stand at several steps of its plan, or have left it, and an experimenter.

Participants are walked to their steps by the study's own functions (their trials end
at once, without a simulation: tests/study/test_progress.py ``walk_to``), so each has
the rows a real participant there would have."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session

from server.settings import Settings
from server.webapp.app import create_app
from study.participants.data_deletion import delete_data
from study.participants.enrolment import create_study, exclude, withdraw
from study.storage.database import make_engine
from study.storage.tables import Participant
from tests.lab import LAB_CONTACT
from tests.server.admin import Account, cheap_password_hashing, log_in, make_account
from tests.study.test_progress import SHORT, SYSTEMS, walk_to

WALKERS = ("welcome", "about-you", "joystick", "b1-tutorial", "b1-trial-1", "b1-tlx", "b1-likert", "ranking")
"""The steps the fuzzed participants stand at, one each: every kind of body the API
takes (SHORT's plan: welcome, consent, about-you, joystick, b1-tutorial, b1-practice-1,
b1-trial-1, b1-tlx, b1-likert, b2-…, ranking, finish)."""
OTHER = "other"
"""A participant midway (at b2-tlx, with answers and trials), whom no fuzz addresses."""
LEFT = ("withdrawn", "excluded", "deleted", "finished")
"""Participants whose link changes nothing any more: withdrawn (at b1-tlx), excluded
(at b1-tlx), withdrawn with their data deleted, and finished (every step done)."""
ACTOR = "cli:fuzz-tests"


@dataclass(frozen=True)
class Person:
    id: int
    code: str
    token: str


@dataclass(frozen=True)
class Lab:
    study_id: int
    people: dict[str, Person]
    """By role: a step of WALKERS, OTHER, or one of LEFT."""
    experimenter: Account


@pytest.fixture(autouse=True)
def _cheap_passwords(monkeypatch) -> Iterator[None]:
    yield from cheap_password_hashing(monkeypatch)


def _person(participant: Participant) -> Person:
    assert participant.id is not None
    return Person(participant.id, participant.code, participant.token)


@pytest.fixture
def lab(engine) -> Lab:
    return _make_lab(engine)


def _make_lab(engine) -> Lab:
    roles = [*WALKERS, OTHER, *LEFT]
    with Session(engine) as session:
        study, enrolled = create_study(
            session, SHORT, len(roles), contact=LAB_CONTACT, known_systems=SYSTEMS, seed=19
        )
        by_role = dict(zip(roles, enrolled, strict=True))
        for role in WALKERS:
            walk_to(session, by_role[role], role)
        walk_to(session, by_role[OTHER], "b2-tlx")
        for role in ("withdrawn", "excluded", "deleted"):
            walk_to(session, by_role[role], "b1-tlx")
        withdraw(session, by_role["withdrawn"], actor=ACTOR)
        exclude(session, by_role["excluded"], actor=ACTOR)
        delete_data(session, by_role["deleted"], actor=ACTOR)
        walk_to(session, by_role["finished"], "finish")
        assert study.id is not None
        people = {role: _person(participant) for role, participant in by_role.items()}
        study_id = study.id
    return Lab(study_id, people, make_account(engine))


@pytest.fixture
def client(database_url, lab) -> Iterator[TestClient]:
    """The app on the lab's database, without the 3D view; a server error comes back as
    its answer (500) rather than raised, as a browser would see it."""
    yield from _client(database_url)


def _client(database_url: str) -> Iterator[TestClient]:
    settings = Settings(viewer=False, max_sessions=2, database_url=database_url)
    with TestClient(create_app(settings), raise_server_exceptions=False) as test_client:
        yield test_client


@pytest.fixture
def admin_client(client, lab) -> TestClient:
    """``client`` logged in as the lab's experimenter."""
    return _logged_in(client, lab)


def _logged_in(client: TestClient, lab: Lab) -> TestClient:
    response = log_in(client, lab.experimenter.name, lab.experimenter.password)
    assert response.status_code == 303, response.text
    return client


@pytest.fixture(scope="module")
def shared_lab(module_database_url) -> Iterator[Lab]:
    """The lab, made once for a module whose tests change nothing in it: each asks for
    refusals, or compares answers, and a test that checks the rows after has its own."""
    with pytest.MonkeyPatch.context() as monkeypatch:
        for _ in cheap_password_hashing(monkeypatch):
            engine = make_engine(module_database_url)
            yield _make_lab(engine)
            engine.dispose()


@pytest.fixture(scope="module")
def shared_client(module_database_url, shared_lab) -> Iterator[TestClient]:
    """``client`` on the shared lab's database."""
    yield from _client(module_database_url)


@pytest.fixture(scope="module")
def shared_admin_client(shared_client, shared_lab) -> TestClient:
    """``shared_client`` logged in as the lab's experimenter."""
    return _logged_in(shared_client, shared_lab)
