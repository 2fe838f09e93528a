"""Which names the settings read: every POINTANDGO_* one must be a setting (a typo is
refused, not ignored), and the other names of a .env are Compose's (docker-compose.yml
reads the same file), which the app leaves alone."""

from __future__ import annotations

import pytest

from server.settings import SettingsError, load_settings

COMPOSE_ENV = "STUDY_DOMAIN=study.example.org\nTLS_MODE=files\nPOSTGRES_PASSWORD=abc123\nHTTPS_PORT=443\n"


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_a_compose_env_file_beside_the_app_leaves_its_own_names_to_compose(folder):
    (folder / ".env").write_text(COMPOSE_ENV + "POINTANDGO_SANDBOX=false\n")
    assert load_settings().sandbox is False, "its POINTANDGO_* names are read"


def test_an_unknown_pointandgo_name_in_env_is_refused_by_name(folder):
    (folder / ".env").write_text(COMPOSE_ENV + "POINTANDGO_SECRT_KEY=" + "k" * 40 + "\n")
    with pytest.raises(SettingsError, match="no such setting: POINTANDGO_SECRT_KEY"):
        load_settings()


def test_an_unknown_pointandgo_variable_is_refused_by_name(folder, monkeypatch):
    monkeypatch.setenv("POINTANDGO_MAX_SESION", "4")
    with pytest.raises(SettingsError, match="no such setting: POINTANDGO_MAX_SESION"):
        load_settings()
