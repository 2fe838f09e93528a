#!/usr/bin/env python3
"""Set-up and chores, with nothing but Python: the README's two commands.

    python3 dev.py run         install into .venv, then start the web server (http://127.0.0.1:8000)
    python3 dev.py test        install into .venv with the dev tools, then lint, type-check and test
    python3 dev.py benchmark   print the benchmarks' figures
    python3 dev.py pictures    re-render the scene pictures in docs/images/

Standard library only, so it runs on a machine that has just Python >= 3.11.
"""

from __future__ import annotations

import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PICTURE_OPTIONS = ("--width", "960", "--height", "600")


def sh(*command: str | Path) -> None:
    """Run a command from the repository root; stop with its exit code if it fails."""
    completed = subprocess.run([str(part) for part in command], cwd=ROOT, env=_env(), check=False)
    if completed.returncode != 0:
        sys.exit(completed.returncode)


def _env() -> dict[str, str]:
    # Offscreen rendering without a display: EGL (Debian: libegl1, libgl1-mesa-dri).
    return {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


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
    install("[dev]")
    sh(BIN / "ruff", "check", ".")
    sh(BIN / "ruff", "format", "--check", ".")
    sh(BIN / "mypy")
    sh(BIN / "pytest")


def benchmark() -> None:
    install()
    for script in ("scene_step", "control_step", "tracking", "live_sessions"):
        sh(BIN / "python", f"benchmarks/{script}.py")


def pictures() -> None:
    install()
    for name in scene_names():
        out = f"docs/images/scene-{name}.png"
        sh(BIN / "pointandgo", "render", "--scene", name, "--out", out, *PICTURE_OPTIONS)
    for system in ("png", "cartesian"):
        out = f"docs/images/frames-{system}.png"
        view = ("--scene", "banana", "--camera", "gripper_view", "--seed", "3", "--frames", system)
        sh(BIN / "pointandgo", "render", *view, "--out", out, "--width", "800", "--height", "500")


COMMANDS = {"run": run, "test": test, "benchmark": benchmark, "pictures": pictures}

if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] not in COMMANDS:
        sys.exit(f"usage: python3 dev.py {{{','.join(COMMANDS)}}}")
    COMMANDS[sys.argv[1]]()
