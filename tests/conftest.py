"""Test-wide set-up."""

import os

from hypothesis import settings

# MuJoCo chooses its OpenGL backend at first import; offscreen rendering on a
# machine without a display needs EGL (.ci/run installs Debian's libegl1 and
# libgl1-mesa-dri). Must run before any test module imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")

# Property tests that simulate: a few examples each in CI, many on demand
# (HYPOTHESIS_PROFILE=thorough). No deadline: a simulated example takes ~0.1 s.
# In CI the draws are the same every run (derandomize): a run is red or green by
# the code, never by the luck of the draw; the thorough profile explores, and
# each property also has fixed @example cases for the bugs it must catch.
settings.register_profile("ci", max_examples=12, deadline=None, derandomize=True)
settings.register_profile("thorough", max_examples=80, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
