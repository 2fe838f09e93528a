"""Server tests run without the viser view unless they ask for it (it takes a port and a thread).
Admin tests: ``experimenter`` (an account) and ``admin_client`` (logged in as it); see
tests/server/admin.py for csrf_of and admin_post."""

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from server.settings import Settings
from server.webapp.app import create_app
from tests.server.admin import Account, cheap_password_hashing, log_in, make_account


@pytest.fixture(autouse=True)
def _cheap_passwords(monkeypatch) -> Iterator[None]:
    """Server tests hash passwords cheaply (tests/server/admin.py: CHEAP_ARGON2)."""
    yield from cheap_password_hashing(monkeypatch)


@pytest.fixture
def settings() -> Settings:
    """Four places, two of them the sandbox's (its default share, a half), both open to
    the test client's one address."""
    return Settings(viewer=False, max_sessions=4)


@pytest.fixture
def client(settings):
    with TestClient(create_app(settings)) as test_client:
        yield test_client


@pytest.fixture
def session(client):
    response = client.post("/api/sessions", json={"scene": "cabinet", "system": "png", "seed": 2})
    assert response.status_code == 201
    return response.json()


@pytest.fixture
def experimenter(engine) -> Account:
    """An enabled experimenter account in the test's database (name, password, id)."""
    return make_account(engine)


@pytest.fixture
def admin_client(database_url, experimenter) -> Iterator[TestClient]:
    """A TestClient on an app on the test's database, logged in as ``experimenter``."""
    app = create_app(Settings(viewer=False, max_sessions=3, database_url=database_url))
    with TestClient(app) as test_client:
        response = log_in(test_client, experimenter.name, experimenter.password)
        assert response.status_code == 303, response.text
        yield test_client
