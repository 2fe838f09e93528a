"""A synthesized trial log, against the definitions its metrics are computed with
(study.metrics): the pauses and mode switches laid out are the ones counted, the
trial lasts what it was given, and the pinch never outruns the speed cap."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers import make_system
from scenes import make_scene
from server.demo.motion import synthesize
from server.demo.tasks import motion_for
from server.demo.timeline import PAUSE_TICKS, lay_out
from server.teleop import CONTROL_DT_S, Teleoperation
from study.metrics import trial_metrics

PAUSE_THRESHOLD_S = 0.1
CAP_M_S = 0.1


@pytest.fixture(scope="module")
def banana():
    """The banana task's real start (a reset, seed 4) and its motion."""
    teleop = Teleoperation(make_scene("banana"), make_system("png"))
    start = teleop.reset(seed=4).as_record() | {"tick": 0}
    return start, motion_for("banana", teleop.scene, {})


@given(
    seconds=st.floats(40.0, 240.0),
    pauses=st.integers(0, 80),
    switches=st.integers(0, 25),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_metrics_of_a_synthesized_log_count_what_was_laid_out(banana, seconds, pauses, switches, seed):
    start, motion = banana
    rng = np.random.default_rng(seed)
    n = round(seconds / CONTROL_DT_S) + 1
    timeline = lay_out(n, pauses, switches, ("translation", "rotation"), rng, settle_ticks=60)
    records = synthesize(start, timeline, motion, rng, reach=1.0, success=True, cap_m_s=CAP_M_S)
    metrics = trial_metrics(records, pause_threshold_s=PAUSE_THRESHOLD_S)
    assert (metrics.pauses, metrics.mode_switches) == (timeline.pauses, timeline.mode_switches)
    assert metrics.completion_time_s == pytest.approx((n - 1) * CONTROL_DT_S)
    assert metrics.success
    if n > 2 * PAUSE_TICKS * (pauses + switches + 1) * 10:  # room for all of them
        assert timeline.mode_switches == switches
        assert timeline.pauses == max(pauses, switches)
    pinch = np.array([record["pinch_pos"] for record in records])
    assert (np.linalg.norm(np.diff(pinch, axis=0), axis=1) / CONTROL_DT_S).max() <= CAP_M_S * 1.01


def test_every_pause_laid_out_is_above_the_threshold_and_every_gap_below():
    assert PAUSE_TICKS * CONTROL_DT_S > PAUSE_THRESHOLD_S
    rng = np.random.default_rng(1)
    timeline = lay_out(6001, 10, 3, ("translation", "rotation"), rng)
    gaps = [interval for interval in timeline.intervals if not interval.pause]
    assert all((interval.stop - interval.start) * CONTROL_DT_S < PAUSE_THRESHOLD_S for interval in gaps)
    pauses = [interval for interval in timeline.intervals if interval.pause]
    assert all(interval.stop - interval.start >= PAUSE_TICKS for interval in pauses)


def test_a_timed_out_trial_gets_part_of_the_way_and_never_succeeds(banana):
    start, motion = banana
    rng = np.random.default_rng(2)
    timeline = lay_out(30001, 60, 10, ("translation", "rotation"), rng)
    records = synthesize(start, timeline, motion, rng, reach=0.6, success=False, cap_m_s=CAP_M_S)
    assert not any(record["success"] for record in records)
    assert not records[-1]["progress"]["banana_in_bowl"]
