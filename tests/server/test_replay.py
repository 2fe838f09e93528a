"""A trial recorded by a live session replays exactly: the same scene, system, settings
and seed, fed the logged joystick samples, walks the logged pinch path again."""

import json
import math
import threading
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from controllers import JoystickSample, make_system, system_identity
from controllers.stick_after_switch import STICK_AFTER_SWITCH
from scenes import make_scene
from server.cli import app
from server.live.session import LiveSession
from server.live.trial_log import TrialSpec
from server.replay import ReplayError, ReplaySpec, SystemChangedError, drive_lines, replay_error_m, resimulate
from server.teleop import Teleoperation
from study.participants.trials import GUIDES_SETTING, trial_settings
from study.storage.tables import Participant, Trial
from tests.ticks import Collected
from tests.waiting import until

REPLAY_TOLERANCE_M = 1e-3
"""The issue's bound: every logged pinch position within 1 mm."""
TIME_LIMIT_S = 4.0


def _participant(session, stop):
    """A participant at 60 Hz: the stick in several directions, the gripper closed and
    opened, two mode switches, and two gaps in the input (a stalled page)."""
    script = [
        (0.0, 0.6, JoystickSample(x=0.3, y=0.8)),
        (0.6, 0.65, JoystickSample(buttons=frozenset({"close"}))),
        (0.65, 1.1, JoystickSample(twist=0.5, y=-0.2)),
        (1.1, 1.5, None),  # nothing arrives: nobody at the stick
        (1.5, 1.55, JoystickSample(buttons=frozenset({"mode"}))),
        (1.55, 2.3, JoystickSample(x=-0.6, y=0.4)),
        (2.3, 2.35, JoystickSample(buttons=frozenset({"mode", "open"}))),
        (2.35, 3.0, "wave"),
        (3.0, 3.3, None),
        (3.3, 3.9, JoystickSample(y=0.5, twist=-0.3)),
    ]
    start = time.monotonic()
    while not stop.is_set():
        now = time.monotonic() - start
        step = next((s for s in script if s[0] <= now < s[1]), None)
        if step is None and now >= script[-1][1]:
            return
        sample = step[2] if step else None
        if sample == "wave":
            sample = JoystickSample(x=0.7 * math.sin(9 * now), y=0.5 * math.cos(5 * now), twist=0.2)
        if sample is not None:
            session.put_input(sample, time.monotonic())
        time.sleep(1 / 60)


@pytest.fixture(scope="module", params=["png", "cartesian", "png-vel"])
def recorded(request):
    """A live trial of each system (banana, seed 5, with noise, a 4 s limit), its spec and log."""
    from server.settings import Settings

    listener, stop = Collected(), threading.Event()
    control = {"linear_speed_m_s": 0.08, "alpha_rad": math.radians(40.0)}
    trial = TrialSpec(trial_id=1, seed=5, noise=True, time_limit_s=TIME_LIMIT_S)
    session = LiveSession(
        "replay",
        "banana",
        request.param,
        Settings(viewer=False),
        control=control,
        trial=trial,
        listener=listener,
    )
    driver = threading.Thread(target=_participant, args=(session, stop))
    try:
        driver.start()
        until(lambda: listener.ended is not None, timeout_s=TIME_LIMIT_S + 10)
    finally:
        stop.set()
        driver.join()
        session.close("the test is over")
    identity = system_identity(request.param, "banana")  # what the trial's row records
    spec = ReplaySpec("banana", request.param, seed=5, noise=True, control=control, identity=identity)
    return spec, listener


def test_the_live_trial_is_logged_whole(recorded):
    _, listener = recorded
    records = listener.records()
    assert [r["tick"] for r in records] == list(range(len(records))), "every tick, from the start, in order"
    assert listener.ended.outcome == "timeout"
    assert listener.ended.ticks == len(records) == round(TIME_LIMIT_S / 0.01) + 1
    assert [b.seq for b in listener.batches] == list(range(len(listener.batches)))
    assert records[-1]["t"] == pytest.approx(TIME_LIMIT_S)
    assert not all(r["present"] for r in records), "the gaps were logged as nobody at the stick"
    assert {r["mode"] for r in records} == {"translation", "rotation"}
    assert {r["gripper_command"] for r in records} == {0.0, 1.0}
    kinds = [e["kind"] for b in listener.batches for e in b.events]
    assert kinds[0] == "start"
    assert kinds[-1] == "timeout"
    assert kinds.count("mode_switch") == 2
    assert kinds.count("gripper") == 2


def test_replay_reproduces_every_logged_pinch_position(recorded):
    spec, listener = recorded
    records = listener.records()
    error_m = replay_error_m(spec, records)
    assert error_m <= REPLAY_TOLERANCE_M
    ticks = resimulate(spec, records)
    assert [r["mode"] for r in records] == [tick.mode for tick in ticks]
    path = np.array([r["pinch_pos"] for r in records])
    assert np.linalg.norm(np.diff(path, axis=0), axis=1).sum() > 0.05, "the arm went somewhere"


def test_a_wrong_seed_does_not_replay(recorded):
    """The check has teeth: another start pose gives another path."""
    spec, listener = recorded
    other = ReplaySpec(
        spec.scene, spec.system, seed=spec.seed + 1, noise=True, control=spec.control, identity=spec.identity
    )
    assert replay_error_m(other, listener.records()) > 10 * REPLAY_TOLERANCE_M


def test_the_log_drives_the_same_run_with_pointandgo_drive(recorded):
    """The exported log, as `pointandgo drive` input lines, with the trial's seed and
    control settings, drives the same pinch path from the command line."""
    spec, listener = recorded
    records = listener.records()
    lines = "".join(json.dumps(line) + "\n" for line in drive_lines(records))
    assert '"present": false' in lines
    arguments = ["--scene", spec.scene, "--system", spec.system, "--seed", str(spec.seed)]
    arguments += ["--control", json.dumps(spec.control), "--duration", str(records[-1]["t"]), "--inputs", "-"]
    result = CliRunner().invoke(app, ["drive", *arguments], input=lines)
    assert result.exit_code == 0, result.output
    driven = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(driven) == len(records)
    error = max(math.dist(d["pinch_pos"], r["pinch_pos"]) for d, r in zip(driven, records, strict=True))
    assert error <= REPLAY_TOLERANCE_M
    assert [d["present"] for d in driven] == [r["present"] for r in records]


def test_the_drive_command_takes_the_lines_and_records_presence():
    """`pointandgo drive` reads `present` and writes it, with the sample each tick took."""
    lines = "".join(
        json.dumps(line) + "\n"
        for line in [{"t": 0.0, "axes": [0, 1, 0]}, {"t": 0.2, "axes": [0, 1, 0], "present": False}]
    )
    result = CliRunner().invoke(
        app,
        ["drive", "--scene", "banana", "--system", "png", "--duration", "0.5", "--inputs", "-"],
        input=lines,
    )
    assert result.exit_code == 0, result.output
    out = [json.loads(line) for line in result.stdout.splitlines()]
    assert [r["present"] for r in out[1:]] == [True] * 20 + [False] * 30
    assert all(len(r["qd"]) == 7 for r in out)


def test_a_log_that_does_not_start_at_the_trial_start_is_refused():
    spec = ReplaySpec("banana", "png", seed=1)
    with pytest.raises(ReplayError, match="holds every tick from 0"):
        resimulate(spec, [{"tick": 3, "axes": [0, 0, 0], "buttons": []}])
    with pytest.raises(ReplayError, match="empty"):
        resimulate(spec, [])


def test_the_spec_of_a_stored_trial():
    """Trial.settings carries the control settings and the start noise (study.participants.progress)."""

    row = Trial(
        participant_id=1,
        preset_version="1",
        step_key="b1-trial-1",
        block=1,
        system="png",
        task="translation",
        kind="recorded",
        index=1,
        seed=7,
        scene_options={"position": "left"},
        modes=["translation"],
        settings={
            "alpha_deg": 45.0,
            "linear_speed_m_s": 0.05,
            "start_noise": False,
            "pause_threshold_s": 0.1,
        },
    )
    spec = ReplaySpec.of_trial(row)
    assert spec == ReplaySpec(
        "translation",
        "png",
        seed=7,
        noise=False,
        modes=("translation",),
        scene_options={"position": "left"},
        control={"alpha_rad": math.radians(45.0), "linear_speed_m_s": 0.05},
    )


def _held_through_a_switch(identity):
    """A run of png whose tilt is held through a mode switch, as the system with that
    identity runs it; its records as a trial's log holds them."""
    system = make_system("png", scene="banana")
    system.run_as(system.stated_identity(identity))
    teleop = Teleoperation(make_scene("banana"), system)
    ticks = [teleop.reset(seed=3)]
    samples = [JoystickSample(buttons=frozenset({"mode"}))] + [JoystickSample(y=0.6)] * 40
    samples += [JoystickSample(y=0.6, buttons=frozenset({"mode"}))] + [JoystickSample(y=0.6)] * 40
    ticks += [teleop.tick(sample) for sample in samples]
    return [{**tick.as_record(), "tick": index} for index, tick in enumerate(ticks)]


def test_a_trial_recorded_before_the_stick_waited_for_neutral_replays_as_it_ran():
    """Before issue 18 a tilt held through a mode switch drove the new mode at once, and
    a trial recorded no identity: its replay takes the held stick at once too. A trial
    of this version records that its stick waits for neutral, and replays so."""
    old = _held_through_a_switch({})
    assert math.dist(old[-1]["pinch_pos"], old[42]["pinch_pos"]) > 0.015, "the old jump"
    recorded_before = ReplaySpec("banana", "png", seed=3)
    assert replay_error_m(recorded_before, old) < 1e-6
    identity = system_identity("png", "banana")
    now = _held_through_a_switch(identity)
    assert replay_error_m(ReplaySpec("banana", "png", seed=3, identity=identity), now) < 1e-6
    assert replay_error_m(recorded_before, now) > 0.015, "the two behaviours differ"


def test_a_stick_behaviour_this_version_does_not_have_is_refused():
    spec = ReplaySpec("banana", "png", seed=3, identity={STICK_AFTER_SWITCH: "waits-for-a-second"})
    with pytest.raises(SystemChangedError, match=r"waits-for-a-second.*taken-at-once"):
        resimulate(spec, [{"tick": 0}])


def test_a_stored_trial_says_whether_its_view_drew_the_guide_arrows():
    """A trial of this version records that its participant's view drew no guide arrows,
    and its replay draws none; one stored before the setting was drew Point and Go's."""
    study = {
        "alpha_deg": 45.0,
        "linear_speed_m_s": 0.1,
        "angular_speed_rad_s": 0.5,
        "start_noise": True,
        "trial_time_limit_s": 300.0,
        "pause_threshold_s": 0.1,
    }
    participant = Participant(study_id=1, code="P01", token="t", speed_scale=1.0, dead_zone=0.1)
    now = trial_settings(study, participant, free=False)
    old = {key: value for key, value in now.items() if key != GUIDES_SETTING}

    def row(settings):
        return Trial(
            **{"participant_id": 1, "preset_version": "1", "step_key": "b1-trial-1", "block": 1},
            **{"system": "png", "task": "banana", "kind": "recorded", "index": 1, "seed": 7},
            **{"scene_options": {}, "modes": ["translation", "rotation"], "settings": settings},
        )

    assert now[GUIDES_SETTING] is False
    assert not ReplaySpec.of_trial(row(now)).guides
    assert ReplaySpec.of_trial(row(old)).guides
