"""Test-wide set-up."""

import os

# MuJoCo chooses its OpenGL backend at first import; offscreen rendering on a
# machine without a display needs EGL (.ci/run installs Debian's libegl1 and
# libgl1-mesa-dri). Must run before any test module imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")
