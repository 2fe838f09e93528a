"""Server tests run without the viser view unless they ask for it (it takes a port and a thread)."""

import pytest

from server.settings import Settings


@pytest.fixture
def settings() -> Settings:
    return Settings(viewer=False, max_sessions=3)
