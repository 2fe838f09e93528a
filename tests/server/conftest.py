"""Server tests run without the viser view unless they ask for it (it takes a port and a thread)."""

import pytest
from fastapi.testclient import TestClient

from server.settings import Settings
from server.webapp.app import create_app


@pytest.fixture
def settings() -> Settings:
    return Settings(viewer=False, max_sessions=3)


@pytest.fixture
def client(settings):
    with TestClient(create_app(settings)) as test_client:
        yield test_client


@pytest.fixture
def session(client):
    response = client.post("/api/sessions", json={"scene": "cabinet", "system": "png", "seed": 2})
    assert response.status_code == 201
    return response.json()
