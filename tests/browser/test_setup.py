"""The README's test command does the set-up the browser tests need: `python3 dev.py
test` installs the missing Debian packages as root, or stops at once with the one
command that would; .ci/run only calls it."""

import subprocess
import threading
from pathlib import Path

import pytest

import dev

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def machine(monkeypatch):
    """A Debian machine where chromium is missing: the commands dev.py runs are recorded."""
    installed = set(dev.SYSTEM_PACKAGES) - {"chromium"}
    commands = []

    def run(command, **_):
        commands.append(command)
        if command[0] == "dpkg-query":
            status = "install ok installed" if command[-1] in installed else "unknown ok not-installed"
            return subprocess.CompletedProcess(command, 0, stdout=status)
        return subprocess.CompletedProcess(command, 0)

    monkeypatch.setattr(dev.subprocess, "run", run)
    monkeypatch.setattr(dev.shutil, "which", lambda name: f"/usr/bin/{name}")
    return commands


def _apt(commands):
    return [command for command in commands if command[0] == "apt-get"]


def test_as_root_the_missing_packages_are_installed(machine, monkeypatch):
    monkeypatch.setattr(dev.os, "geteuid", lambda: 0)
    dev.install_system_packages()
    update, install = _apt(machine)
    assert update[:2] == ["apt-get", "update"]
    assert install[:2] == ["apt-get", "install"]
    assert install[-1] == "chromium"
    assert "libegl1" not in install, "only what is missing"


def test_without_root_it_stops_at_once_with_the_command_that_would(machine, monkeypatch):
    monkeypatch.setattr(dev.os, "geteuid", lambda: 1000)
    with pytest.raises(SystemExit) as stopped:
        dev.install_system_packages()
    assert "sudo apt-get install -y --no-install-recommends chromium" in str(stopped.value)
    assert _apt(machine) == [], "nothing tried"


def test_apt_gets_output_kept_aside_is_said_when_it_fails(monkeypatch):
    """dev.py test keeps apt-get's output out of the lint's, and says it if it fails."""

    def run(command, stdout=None, **_):
        if command[1] == "install":
            stdout.write("E: Unable to locate package chromium\n")
            return subprocess.CompletedProcess(command, 100)
        return subprocess.CompletedProcess(command, 0)

    monkeypatch.setattr(dev.subprocess, "run", run)
    with pytest.raises(SystemExit) as stopped:
        dev.apt_install(["apt-get", "install", "-y", "--no-install-recommends", "chromium"], captured=True)
    said = str(stopped.value)
    assert "E: Unable to locate package chromium" in said
    assert "could not install chromium: `apt-get install -y --no-install-recommends chromium` failed" in said


def test_the_test_command_sets_up_and_lints_while_the_packages_install_and_tests_once_they_are(
    monkeypatch,
):
    """apt-get is under way before the venv is made, and still while ruff runs (it waits
    for it): the tests start only once it is done, mypy beside the first of them."""
    steps = []
    asked, linted = threading.Event(), threading.Event()

    def apt_install(command, **_) -> None:
        steps.append("packages asked for")
        asked.set()
        assert linted.wait(timeout=10.0), "the lint ran while they installed"
        steps.append("packages installed")

    def make_venv(extras="", **_) -> None:
        assert asked.wait(timeout=10.0), "apt-get was under way first"
        steps.append("venv")

    def run(*command) -> None:
        steps.append(Path(str(command[0])).name)
        if steps[-1] == "ruff":
            linted.set()

    def run_beside(beside, *command) -> None:
        names = [Path(str(part)).name for part in (*command[:1], *beside)]
        steps.append(f"{names[0]} beside {' '.join(names[1:])}")

    monkeypatch.delenv("PYTHONDONTWRITEBYTECODE", raising=False)  # dev.test() takes it away
    monkeypatch.setattr(dev, "system_packages_command", lambda: ["apt-get", "install", "chromium"])
    monkeypatch.setattr(dev, "apt_install", apt_install)
    monkeypatch.setattr(dev, "install", make_venv)
    monkeypatch.setattr(dev, "sh", run)
    monkeypatch.setattr(dev, "sh_beside", run_beside)
    dev.test()
    assert steps.index("packages asked for") < steps.index("venv") < steps.index("ruff")
    assert steps.index("ruff") < steps.index("packages installed")
    tests = ["pytest beside nice -n 19 mypy", "pytest"]
    assert steps[-3:] == ["packages installed", *tests], "the tests once the packages are in"


def test_without_root_the_test_command_stops_before_it_installs_anything(machine, monkeypatch):
    monkeypatch.setattr(dev.os, "geteuid", lambda: 1000)
    monkeypatch.delenv("PYTHONDONTWRITEBYTECODE", raising=False)
    monkeypatch.setattr(dev, "install", lambda *_, **__: pytest.fail("the venv was made"))
    with pytest.raises(SystemExit) as stopped:
        dev.test()
    assert "sudo apt-get install" in str(stopped.value)
    assert _apt(machine) == []


def test_ci_runs_the_readme_commands_only():
    """The README's test command, then its deployment test, and nothing else."""
    script = (ROOT / ".ci" / "run").read_text()
    commands = [line for line in script.splitlines() if line and not line.startswith("#")]
    assert commands[-2:] == ["python3 dev.py test", "python3 dev.py test-deploy"]
    readme = (ROOT / "README.md").read_text()
    assert all(command in readme for command in commands[-2:])
    assert "apt-get" not in "\n".join(commands), "dev.py installs the packages"
