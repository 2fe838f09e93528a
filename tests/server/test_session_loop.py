"""A session loop keeps real time, stops the arm when input stops, resets and closes."""

import time

import numpy as np
import pytest

from controllers import JoystickSample
from server.live.cues import CueFinder
from server.live.loop import SessionLoop
from server.live.trial_log import TrialSpec
from tests.waiting import until


@pytest.fixture
def session(settings):
    live = SessionLoop("banana", "png", settings, seed=1)
    live.start()
    yield live
    live.close()


def test_it_runs_in_real_time(session):
    wall_start, sim_start = time.monotonic(), session.latest.t
    time.sleep(1.2)
    simulated = session.latest.t - sim_start
    elapsed = time.monotonic() - wall_start
    assert simulated == pytest.approx(elapsed, rel=0.1)
    assert session.real_time_factor() == pytest.approx(1.0, abs=0.05)
    assert session.slips == 0


def test_input_drives_the_arm_and_silence_stops_it(session):
    start = session.latest.pinch_pos
    session.latch.put(JoystickSample(y=1.0), time.monotonic())
    # no more input: after input_timeout_s nobody is at the stick and the arm stops
    until(lambda: session.latch.stale(time.monotonic()))
    time.sleep(0.3)
    stopped_at = session.latest.pinch_pos
    moved = np.linalg.norm(stopped_at - start)
    assert 0.005 < moved < 0.04, "moved for about the input timeout, at most 0.1 m/s"
    time.sleep(0.3)
    assert np.linalg.norm(session.latest.pinch_pos - stopped_at) < 0.002, "and stays stopped"


def test_a_press_switches_the_mode(session):
    now = time.monotonic()
    session.latch.put(JoystickSample(buttons=frozenset({"mode"})), now)
    session.latch.put(JoystickSample(), now + 0.001)
    until(lambda: session.latest.mode_switches == 1)
    assert session.latest.mode == "rotation"


def test_reset_starts_the_trial_again(session):
    time.sleep(0.2)
    assert session.latest.t > 0.1
    session.reset(seed=4)
    assert session.latest.t < 0.1


def test_close_stops_the_loop(session):
    session.close()
    assert not session.running
    ticks = session.ticks
    time.sleep(0.1)
    assert session.ticks == ticks


class FrameCatcher:
    """Stands in for a session's SceneViewer: wants every frame and keeps what it is offered."""

    watched = True

    def __init__(self, model):
        self.cue_finder = CueFinder(model)
        self.frames = []

    def wants_frame(self, now_s):
        return True

    def offer(self, frame, now_s):
        self.frames.append(frame)

    def close(self):
        pass


@pytest.mark.parametrize("trial", [None, TrialSpec(trial_id=1, seed=1)], ids=["sandbox", "study trial"])
def test_only_the_sandbox_view_draws_the_systems_guide_arrows(settings, trial):
    """Point and Go is the system with guide arrows (its pointing direction; the goal in
    rotation mode). The paper's participants saw only the real gripper, and every
    system's view is to be the same (docs/architecture.md, "The 3D view"): a study
    trial's frames carry none. The sandbox, which names its systems, keeps them."""
    live = SessionLoop("banana", "png", settings, trial=trial)
    live.viewer = catcher = FrameCatcher(live.teleop.scene.model)
    live.start()
    try:
        live.begin(time.monotonic(), "input")
        now = time.monotonic()
        live.latch.put(JoystickSample(y=0.5, buttons=frozenset({"mode"})), now)  # into rotation mode
        until(lambda: live.latest.mode == "rotation" and len(catcher.frames) > 5)
    finally:
        live.close()
    drawn = {overlay.name for frame in catcher.frames for overlay in frame.overlays}
    if trial is None:
        assert drawn == {"pointing", "rotation_goal"}
    else:
        assert drawn == set()
