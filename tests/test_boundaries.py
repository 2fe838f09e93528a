"""The package boundaries of STYLE.md: the domain packages import no web code, and
the study's domain not the simulator either (it is testable without one)."""

import subprocess
import sys

import pytest

WEB_MODULES = ("fastapi", "viser", "uvicorn", "starlette")


@pytest.mark.parametrize("package", ["scenes", "controllers", "study"])
def test_domain_package_imports_no_web_code(package):
    probe = f"import sys, {package}; print(sorted(m for m in {WEB_MODULES!r} if m in sys.modules))"
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert loaded.stdout.strip() == "[]"


def test_the_study_imports_no_simulator():
    probe = "import sys, study; print(sorted(m for m in ('mujoco', 'pinocchio') if m in sys.modules))"
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert loaded.stdout.strip() == "[]"
