"""Test-wide set-up."""

import os

from hypothesis import settings

# MuJoCo chooses its OpenGL backend at first import; offscreen rendering on a
# machine without a display needs EGL (.ci/run installs Debian's libegl1 and
# libgl1-mesa-dri). Must run before any test module imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")

# Property tests that simulate: a few examples each in CI, many on demand
# (HYPOTHESIS_PROFILE=thorough). No deadline: a simulated example takes ~0.1 s.
settings.register_profile("ci", max_examples=12, deadline=None)
settings.register_profile("thorough", max_examples=80, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
