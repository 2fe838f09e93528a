"""The package boundaries of STYLE.md: the domain packages import no web code, and
the study's domain not the simulator either (it is testable without one).

Every module of a package is imported, not just the package: a subpackage that
its package does not import itself (study.analysis, study.export) is held too."""

import functools
import subprocess
import sys

import pytest

WEB_MODULES = ("fastapi", "viser", "uvicorn", "starlette")
SIMULATOR_MODULES = ("mujoco", "pinocchio")


@functools.cache
def _loaded_after_importing_all_of(package: str) -> frozenset[str]:
    """Which of WEB_MODULES and SIMULATOR_MODULES a fresh interpreter has loaded once it
    has imported every module of ``package`` (one interpreter per package: ~5 s each)."""
    watched = WEB_MODULES + SIMULATOR_MODULES
    probe = (
        "import importlib, pkgutil, sys\n"
        f"root = importlib.import_module({package!r})\n"
        "for module in pkgutil.walk_packages(root.__path__, root.__name__ + '.'):\n"
        "    importlib.import_module(module.name)\n"
        f"print(' '.join(m for m in {watched!r} if m in sys.modules))"
    )
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return frozenset(loaded.stdout.split())


@pytest.mark.parametrize("package", ["scenes", "controllers", "study"])
def test_domain_package_imports_no_web_code(package):
    assert sorted(_loaded_after_importing_all_of(package) & set(WEB_MODULES)) == []


def test_the_study_imports_no_simulator():
    assert sorted(_loaded_after_importing_all_of("study") & set(SIMULATOR_MODULES)) == []


SERVER_STATE_MODULES = (
    *("server.live", "server.webapp", "server.trials", "server.playback", "server.simprocess"),
    *("study.storage", "sqlmodel", "sqlalchemy", "fastapi", "viser"),
)
"""What the simulated participant must not load: the server's own process state (its
sessions, routes, trial runner, database) and the libraries only the server runs."""


def test_the_simulated_participant_loads_nothing_of_the_server():
    """server/bot/ acts as a participant through the real interface only (issue 19): it
    decodes the 3D view's wire format itself, and reads nothing of the server's state."""
    probe = (
        "import importlib, pkgutil, sys\n"
        "root = importlib.import_module('server.bot')\n"
        "for module in pkgutil.walk_packages(root.__path__, root.__name__ + '.'):\n"
        "    importlib.import_module(module.name)\n"
        "importlib.import_module('server.commands.bot')\n"
        f"watched = {SERVER_STATE_MODULES!r}\n"
        "print(' '.join(sorted(m for m in sys.modules if m.startswith(watched))))"
    )
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert loaded.stdout.split() == []
