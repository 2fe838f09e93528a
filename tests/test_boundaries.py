"""The package boundaries of STYLE.md: the domain packages import no web code, and
the study's domain not the simulator either (it is testable without one).

Every module of a package is imported, not just the package: a subpackage that
its package does not import itself (study.analysis, study.export) is held too."""

import subprocess
import sys

import pytest

WEB_MODULES = ("fastapi", "viser", "uvicorn", "starlette")
SIMULATOR_MODULES = ("mujoco", "pinocchio")


def _loaded_after_importing_all_of(package: str, watched: tuple[str, ...]) -> str:
    probe = (
        "import importlib, pkgutil, sys\n"
        f"root = importlib.import_module({package!r})\n"
        "for module in pkgutil.walk_packages(root.__path__, root.__name__ + '.'):\n"
        "    importlib.import_module(module.name)\n"
        f"print(sorted(m for m in {watched!r} if m in sys.modules))"
    )
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return loaded.stdout.strip()


@pytest.mark.parametrize("package", ["scenes", "controllers", "study"])
def test_domain_package_imports_no_web_code(package):
    assert _loaded_after_importing_all_of(package, WEB_MODULES) == "[]"


def test_the_study_imports_no_simulator():
    assert _loaded_after_importing_all_of("study", SIMULATOR_MODULES) == "[]"
