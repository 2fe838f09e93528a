"""The secret key: production refuses to start without a real one, saying how to set
POINTANDGO_SECRET_KEY; development without one makes a random key for the process and
says so in the log."""

from __future__ import annotations

import logging
import secrets

import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from server.settings import MIN_SECRET_KEY_LENGTH, Settings, SettingsError, load_settings
from server.webapp.app import create_app

GOOD_KEY = secrets.token_urlsafe(32)


@pytest.mark.parametrize(
    "key", [None, "", "   ", "changethis", "CHANGEME", "secret", "x" * (MIN_SECRET_KEY_LENGTH - 1)]
)
def test_production_refuses_a_missing_or_placeholder_key_saying_how_to_set_one(key):
    with pytest.raises(ValidationError, match="set POINTANDGO_SECRET_KEY") as raised:
        Settings(environment="production", secret_key=key)
    assert "secrets.token_urlsafe(32)" in str(raised.value)


def test_production_reads_the_environment_and_refuses_there_too(monkeypatch):
    monkeypatch.setenv("POINTANDGO_ENVIRONMENT", "production")
    with pytest.raises(ValidationError, match="production needs a secret key"):
        Settings()

    monkeypatch.setenv("POINTANDGO_SECRET_KEY", GOOD_KEY)
    settings = Settings()
    assert settings.secret_key is not None
    assert settings.secret_key.get_secret_value() == GOOD_KEY
    assert GOOD_KEY not in repr(settings)  # a SecretStr is never printed


def test_an_unknown_environment_is_refused():
    with pytest.raises(ValidationError, match="development"):
        Settings(environment="staging")


def test_production_with_a_real_key_signs_login_forms_with_it(database_url):
    app = create_app(
        Settings(viewer=False, database_url=database_url, environment="production", secret_key=GOOD_KEY)
    )

    assert TestClient(app).get("/admin/login").status_code == 200
    assert app.state.admin_security.signing_key == GOOD_KEY.encode()


def test_development_without_a_key_makes_a_random_one_per_app_and_logs_it(database_url, caplog):
    keys = []
    for _ in range(2):
        app = create_app(Settings(viewer=False, database_url=database_url))
        with caplog.at_level(logging.WARNING):
            assert TestClient(app).get("/admin/login").status_code == 200
        keys.append(app.state.admin_security.signing_key)

    assert keys[0] != keys[1]
    assert len(keys[0]) == 32
    assert "no POINTANDGO_SECRET_KEY" in caplog.text


def test_load_settings_says_what_is_wrong_in_one_line(monkeypatch):
    monkeypatch.setenv("POINTANDGO_PORT", "0")
    monkeypatch.setenv("POINTANDGO_SANDBOX", "perhaps")
    with pytest.raises(SettingsError) as raised:
        load_settings()
    assert str(raised.value) == (
        "POINTANDGO_PORT: Input should be greater than or equal to 1; "
        "POINTANDGO_SANDBOX: Input should be a valid boolean, unable to interpret input"
    )

    monkeypatch.delenv("POINTANDGO_PORT")
    monkeypatch.delenv("POINTANDGO_SANDBOX")
    monkeypatch.setenv("POINTANDGO_ENVIRONMENT", "production")
    with pytest.raises(SettingsError, match=r"^production needs a secret key: set POINTANDGO_SECRET_KEY"):
        load_settings()


def test_serve_refuses_to_start_in_production_without_a_key_in_one_sentence(tmp_path):
    from typer.testing import CliRunner

    from server.cli import app as cli

    env = {"POINTANDGO_ENVIRONMENT": "production", "POINTANDGO_DATABASE_URL": f"sqlite:///{tmp_path}/x.db"}
    result = CliRunner().invoke(cli, ["serve"], env=env)

    assert result.exit_code == 2
    assert result.stderr.startswith("error: production needs a secret key: set POINTANDGO_SECRET_KEY")
    assert "Traceback" not in result.output
    assert not (tmp_path / "x.db").exists()  # refused before the database is touched
