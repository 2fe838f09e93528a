"""What the study's operation tests share: a session on the test's database and a short
study of two participants in it (a module may define its own instead)."""

import pytest
from sqlmodel import Session

from study.participants.enrolment import create_study
from study.storage.tables import Study
from tests.lab import LAB_CONTACT
from tests.study.test_progress import SHORT, SYSTEMS


@pytest.fixture
def session(engine):
    with Session(engine) as session:
        yield session


@pytest.fixture
def study(session) -> Study:
    created, _ = create_study(session, SHORT, 2, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=2024)
    return created
