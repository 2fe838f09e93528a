#!/usr/bin/env python3
"""Set-up and chores, with nothing but Python: the README's two commands.

    python3 dev.py run         install into .venv, then start the web server (http://127.0.0.1:8000)
    python3 dev.py test        the system packages the tests need, .venv with the dev tools, then
                               lint, type-check and test
    python3 dev.py benchmark   print the benchmarks' figures
    python3 dev.py pictures    refresh the README's pictures in docs/images/: the scenes, the
                               control frames, and screenshots of the pages (the browser tests);
                               and the tutorials' pictures in web/static/tutorial/

Standard library only, so it runs on a machine that has just Python >= 3.11.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PICTURE_OPTIONS = ("--width", "960", "--height", "600")
SYSTEM_PACKAGES = ("libegl1", "libgl1-mesa-dri", "chromium", "r-base-core", "pspp")
"""Debian packages the tests need: EGL and Mesa's software rasteriser for MuJoCo's
offscreen rendering (tests/test_cli.py), Chromium for the browser tests, R and PSPP
(SPSS's free twin) to read the export bundle as a lab would (tests/study/test_export_readers.py)."""


def sh(*command: str | Path) -> None:
    """Run a command from the repository root; stop with its exit code if it fails."""
    completed = subprocess.run([str(part) for part in command], cwd=ROOT, env=_env(), check=False)
    if completed.returncode != 0:
        sys.exit(completed.returncode)


def _env() -> dict[str, str]:
    # Offscreen rendering without a display: EGL (Debian: libegl1, libgl1-mesa-dri).
    return {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def missing_system_packages() -> list[str]:
    """The SYSTEM_PACKAGES that dpkg does not list as installed (all of them, if there is
    no dpkg: then the machine is not Debian and the check below says what to do)."""
    if shutil.which("dpkg-query") is None:
        return list(SYSTEM_PACKAGES)
    missing = []
    for package in SYSTEM_PACKAGES:
        status = subprocess.run(
            ["dpkg-query", "-W", "-f=${Status}", package], capture_output=True, text=True, check=False
        )
        if "install ok installed" not in status.stdout:
            missing.append(package)
    return missing


def install_system_packages() -> None:
    """Install the missing SYSTEM_PACKAGES with apt-get as root; where that cannot be
    done (not root, no apt-get), stop at once with the command that would."""
    missing = missing_system_packages()
    if not missing:
        return
    if shutil.which("apt-get") is None:
        sys.exit(
            f"the tests need {', '.join(missing)} (Debian's names): EGL, Mesa's software "
            "OpenGL, Chromium at /usr/bin/chromium, R and PSPP; install them, then run this again"
        )
    command = ["apt-get", "install", "-y", "--no-install-recommends", *missing]
    if getattr(os, "geteuid", lambda: -1)() != 0:
        sys.exit(f"the tests need Debian packages that are missing: run\n  sudo {shlex.join(command)}")
    apt_env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for step in (["apt-get", "update", "-qq"], command):
        if subprocess.run(step, env=apt_env, check=False).returncode != 0:
            sys.exit(f"could not install {', '.join(missing)}: `{' '.join(step)}` failed")


def install(extras: str = "") -> None:
    """Create .venv if needed and install the project (editable) into it."""
    if not (BIN / "python").exists():
        venv.EnvBuilder(with_pip=True).create(VENV)
        sh(BIN / "python", "-m", "pip", "install", "--quiet", "--upgrade", "pip")
    sh(BIN / "python", "-m", "pip", "install", "--quiet", "-e", f".{extras}")


def scene_names() -> list[str]:
    listing = subprocess.run(
        [str(BIN / "pointandgo"), "scenes"], cwd=ROOT, env=_env(), check=True, capture_output=True, text=True
    )
    return listing.stdout.split()


def run() -> None:
    """The app's main job: the web server, on the embedded defaults."""
    install()
    sh(BIN / "pointandgo", "serve")


def test() -> None:
    install_system_packages()
    install("[dev,train]")
    sh(BIN / "ruff", "check", ".")
    sh(BIN / "ruff", "format", "--check", ".")
    sh(BIN / "mypy")
    # Both cores: each test module runs on one worker, so what a module shares (a demo
    # study, a server, a browser) is made once, the long modules first (tests/conftest.py);
    # the browser tests that draw the 3D view after, on their own (two software-rendered
    # 3D views at once, and one misses its time-outs).
    sh(BIN / "pytest", "-n", "2", "--dist", "loadfile", "--no-loadscope-reorder", "-m", "not view3d")
    sh(BIN / "pytest", "-m", "view3d", "tests/browser")


def benchmark() -> None:
    install("[dev]")  # psutil, for the memory figures
    for script in ("scene_step", "control_step", "tracking", "live_sessions", "session_memory"):
        sh(BIN / "python", f"benchmarks/{script}.py")


def pictures() -> None:
    install_system_packages()
    install("[dev]")
    for name in scene_names():
        out = f"docs/images/scene-{name}.png"
        sh(BIN / "pointandgo", "render", "--scene", name, "--out", out, *PICTURE_OPTIONS)
    near = ("--camera", "gripper_view", "--seed", "3", "--cues")
    for system in ("png", "cartesian"):
        out = f"docs/images/frames-{system}.png"
        view = ("--scene", "banana", *near, "--frames", system)
        sh(BIN / "pointandgo", "render", *view, "--out", out, "--width", "800", "--height", "500")
    # The tutorials' pictures (web/static/tutorial/), one per system, in the practice scene.
    for system in ("png", "png-vel", "cartesian", "scl"):
        out = f"web/static/tutorial/{system}.png"
        view = ("--scene", "practice", *near, "--frames", system)
        sh(BIN / "pointandgo", "render", *view, "--out", out, *PICTURE_OPTIONS, "--colors", "256")
    # The pages (sandbox.png, live.png): the browser tests that take them, writing here.
    sh(BIN / "pytest", "tests/browser", "-q", "-m", "pictures", "--pictures", "docs/images")


COMMANDS = {"run": run, "test": test, "benchmark": benchmark, "pictures": pictures}

if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] not in COMMANDS:
        sys.exit(f"usage: python3 dev.py {{{','.join(COMMANDS)}}}")
    COMMANDS[sys.argv[1]]()
