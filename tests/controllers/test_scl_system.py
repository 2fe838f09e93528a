"""SCL as a control system: q̇ = g(s) Q(s) a within the one speed cap, the joint speeds and ranges.

Most properties hold for any map Q, so they run on randomly initialised networks
(scaled over six orders of magnitude: the gain must make any scale safe), with
the kinematics alone; a short run with physics checks the measured pinch speed.
"""

import functools
import hashlib
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from controllers import ControlSettings, JoystickSample, Kinematics, make_system, system_identity
from controllers.scl import system as scl_system
from controllers.scl.model import SCLModel, init_layers, project
from controllers.scl.system import NoWeightsForSceneError, SCLSystem
from scenes import make_scene
from scenes.robot import HOME_Q_RAD, JOINT_SPEED_LIMIT_RAD_S
from server.replay import ReplaySpec, SystemChangedError, resimulate
from server.teleop import Teleoperation
from study.participants.trials import IDENTITY_SETTING
from tests.driving import FREE_SPACE_SCENE

DT = 0.01
SETTINGS = ControlSettings()
CAP_M_S, CAP_RAD_S = SETTINGS.linear_speed_m_s, SETTINGS.angular_speed_rad_s
KINEMATICS = Kinematics()
LIMITED = [int(i) for i in np.flatnonzero(np.isfinite(KINEMATICS.lower_rad))]  # joints 2, 4, 6
STOP_LOW = KINEMATICS.lower_rad + SETTINGS.limit_margin_rad
STOP_HIGH = KINEMATICS.upper_rad - SETTINGS.limit_margin_rad
TICKS_TO_FULL = math.ceil(1.0 / (SETTINGS.linear_accel_m_s2 / CAP_M_S) / DT) + 1
"""Ticks the ramp takes from rest to full tilt (0.1 s), and one more."""


@functools.cache
def random_map(seed: int, scale_exp: int = 0) -> SCLModel:
    """A randomly initialised network whose Q is scaled by 10**scale_exp."""
    layers = list(init_layers(seed))
    weight, bias = layers[-1]
    layers[-1] = (weight * np.float32(10.0**scale_exp), bias)
    return SCLModel.from_layers("banana", tuple(layers))


def scl(seed: int = 0, scale_exp: int = 0) -> SCLSystem:
    return SCLSystem(random_map(seed, scale_exp))


def pinch_twist(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    KINEMATICS.update(q)
    return KINEMATICS.jacobian("pinch") @ qd


def limit_ratio(q: np.ndarray, qd: np.ndarray) -> float:
    """The largest share of a limit the command uses: pinch cap, turn cap, joint speeds."""
    twist = pinch_twist(q, qd)
    return max(
        np.linalg.norm(twist[:3]) / CAP_M_S,
        np.linalg.norm(twist[3:]) / CAP_RAD_S,
        float((np.abs(qd) / JOINT_SPEED_LIMIT_RAD_S).max()),
    )


def assert_within_limits(q: np.ndarray, qd: np.ndarray) -> None:
    twist = pinch_twist(q, qd)
    assert np.linalg.norm(twist[:3]) <= CAP_M_S * (1 + 1e-9)
    assert np.linalg.norm(twist[3:]) <= CAP_RAD_S * (1 + 1e-9)
    assert np.all(np.abs(qd) <= JOINT_SPEED_LIMIT_RAD_S * (1 + 1e-9))


def assert_in_span(q_map: np.ndarray, qd: np.ndarray) -> None:
    """q̇ is Q a for some a: what the map can command (the definition of SCL)."""
    np.testing.assert_allclose(project(q_map, qd), qd, atol=1e-12 + 1e-9 * np.linalg.norm(qd))


sticks = st.builds(JoystickSample, x=st.floats(-1, 1), y=st.floats(-1, 1), twist=st.floats(-1, 1))
starts = st.lists(st.floats(-0.6, 0.6), min_size=7, max_size=7).map(
    lambda offset: np.clip(HOME_Q_RAD + np.array(offset), STOP_LOW, STOP_HIGH)
)
"""Starts around the home pose [rad], every joint inside its range's margin."""


@given(
    seed=st.integers(0, 3),
    scale_exp=st.integers(-3, 3),
    start=starts,
    phases=st.lists(sticks, min_size=1, max_size=4),
)
@example(seed=0, scale_exp=3, start=HOME_Q_RAD, phases=[JoystickSample(1.0, 1.0), JoystickSample(-1.0, -1.0)])
def test_the_command_never_exceeds_the_caps_and_stays_in_the_maps_span(seed, scale_exp, start, phases):
    system = scl(seed, scale_exp)
    q = start
    system.reset(q)
    qd = np.zeros(7)
    for phase in phases:
        for _ in range(25):
            qd = system.step(q, qd, phase, DT).qd_rad_s
            assert_within_limits(q, qd)
            assert_in_span(system.model.matrix(q), qd)
            q = q + qd * DT
            assert np.all(
                (q[LIMITED] >= KINEMATICS.lower_rad[LIMITED]) & (q[LIMITED] <= KINEMATICS.upper_rad[LIMITED])
            )


@given(seed=st.integers(0, 3), scale_exp=st.integers(-3, 3), start=starts, fraction=st.floats(0.05, 1.0))
@example(seed=0, scale_exp=0, start=HOME_Q_RAD, fraction=1.0)
@example(seed=1, scale_exp=3, start=HOME_Q_RAD, fraction=0.5)
def test_full_tilt_in_the_maps_fastest_direction_reaches_the_first_limit(seed, scale_exp, start, fraction):
    """The gain's definition: a unit tilt along Q's fastest direction uses exactly the
    whole of the first limit it meets; a smaller tilt that share of it (the arm held
    where it is, so that the map does not change under it)."""
    system = scl(seed, scale_exp)
    q = start
    system.reset(q)
    q_map = system.model.matrix(q)
    KINEMATICS.update(q)
    jacobian = KINEMATICS.jacobian("pinch")
    candidates = [jacobian[:3] @ q_map / CAP_M_S, jacobian[3:] @ q_map / CAP_RAD_S]
    candidates += [q_map[i : i + 1] / JOINT_SPEED_LIMIT_RAD_S[i] for i in range(7)]
    binding = max(candidates, key=lambda matrix: np.linalg.norm(matrix, 2))
    direction = np.linalg.svd(binding)[2][0]  # the unit tilt it stretches most
    x, y = fraction * direction
    low, high = system.ik.joint_velocity_bounds(q, DT)
    for _ in range(TICKS_TO_FULL):
        qd = system.step(q, np.zeros(7), JoystickSample(float(x), float(y)), DT).qd_rad_s
    if np.any(qd < low) or np.any(qd > high) or np.any(high <= 0) or np.any(low >= 0):
        return  # a joint range acts here: tested below
    assert limit_ratio(q, qd) == pytest.approx(fraction, rel=1e-9)


def push_toward_a_limit(
    seed: int, joint: int, upward: bool, ticks: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """From 0.05 rad inside ``joint``'s stop, the tilt that moves it fastest toward the stop
    at the start, held: (q, q̇) of every tick, kinematics only."""
    system = scl(seed)
    q = HOME_Q_RAD.copy()
    q[joint] = STOP_HIGH[joint] - 0.05 if upward else STOP_LOW[joint] + 0.05
    system.reset(q)
    row = system.model.matrix(q)[joint]
    x, y = (1.0 if upward else -1.0) * row / np.linalg.norm(row)
    qd, states = np.zeros(7), []
    for _ in range(ticks):
        qd = system.step(q, qd, JoystickSample(float(x), float(y)), DT).qd_rad_s
        assert_in_span(system.model.matrix(q), qd)  # slowed on the map's direction, not bent
        states.append((q, qd))
        q = q + qd * DT
    return states


@given(seed=st.integers(0, 3), joint=st.sampled_from(LIMITED), upward=st.booleans())
def test_pushed_toward_a_joint_limit_no_joint_passes_its_margin(seed, joint, upward):
    for q, qd in push_toward_a_limit(seed, joint, upward, ticks=100):
        after = q + qd * DT
        assert np.all(after[LIMITED] <= STOP_HIGH[LIMITED] + 1e-12)
        assert np.all(after[LIMITED] >= STOP_LOW[LIMITED] - 1e-12)


def test_held_against_a_joint_limit_the_whole_motion_stops_at_the_margin():
    """Joint 4 pushed up (a map that keeps pushing it there): it comes to rest at its
    stop, and so does every other joint (the whole command slows, not that joint alone)."""
    states = push_toward_a_limit(seed=0, joint=3, upward=True, ticks=100)
    q, qd = states[-1]
    assert STOP_HIGH[3] - q[3] < 1e-4
    peak = max(np.linalg.norm(qd) for _, qd in states)
    assert np.linalg.norm(qd) < 0.01 * peak


def test_a_neutral_stick_or_no_input_commands_nothing_and_a_release_stops_within_the_fall():
    system = scl()
    q = HOME_Q_RAD
    for idle in (JoystickSample(), JoystickSample(x=1.0, y=1.0, present=False)):
        assert not system.step(q, np.zeros(7), idle, DT).qd_rad_s.any()
    fall_ticks = math.ceil(1.0 / (SETTINGS.linear_decel_m_s2 / CAP_M_S) / DT)  # 33 ms: 4 ticks
    for idle in (JoystickSample(), JoystickSample(x=1.0, y=-1.0, present=False)):
        for _ in range(TICKS_TO_FULL):
            system.step(q, np.zeros(7), JoystickSample(x=1.0, y=-1.0), DT)
        commands = [system.step(q, np.zeros(7), idle, DT).qd_rad_s for _ in range(fall_ticks)]
        assert commands[-2].any(), "still slowing until the fall's last tick"
        assert not commands[-1].any()


def test_a_step_of_the_stick_ramps_at_the_acceleration_cap():
    system = scl()
    q, before = HOME_Q_RAD, np.zeros(7)
    for _ in range(TICKS_TO_FULL + 2):
        qd = system.step(q, np.zeros(7), JoystickSample(x=-1.0, y=0.4), DT).qd_rad_s
        change = pinch_twist(q, qd - before)
        assert np.linalg.norm(change[:3]) <= SETTINGS.linear_accel_m_s2 * DT * (1 + 1e-9)
        assert np.linalg.norm(change[3:]) <= SETTINGS.angular_accel_rad_s2 * DT * (1 + 1e-9)
        before = qd
    assert limit_ratio(q, qd) > 0.0


def test_twist_is_unused():
    one, other = scl(), scl()
    for twist in (-1.0, 0.0, 1.0):
        a = one.step(HOME_Q_RAD, np.zeros(7), JoystickSample(x=0.5, y=0.5, twist=twist), DT).qd_rad_s
        b = other.step(HOME_Q_RAD, np.zeros(7), JoystickSample(x=0.5, y=0.5), DT).qd_rad_s
        np.testing.assert_array_equal(a, b)


def run_with_physics(system: SCLSystem, sticks_: list[JoystickSample], seed: int) -> list[np.ndarray]:
    teleop = Teleoperation(make_scene(FREE_SPACE_SCENE), system)
    positions = [teleop.reset(seed=seed).pinch_pos]
    for stick in sticks_:
        positions += [teleop.tick(stick).pinch_pos for _ in range(40)]
    return positions


PHYSICS_STICKS = [
    JoystickSample(y=1.0),
    JoystickSample(x=-1.0, y=-1.0),
    JoystickSample(x=1.0),
    JoystickSample(),
]


@pytest.mark.parametrize("seed", [1, 2])
def test_with_physics_the_pinch_keeps_within_the_cap(seed):
    """Measured: the pinch's displacement over each 10 ms tick, as `drive` shows it,
    within 3 % of the cap (the other systems' bound, tests/controllers/test_contract.py)."""
    positions = run_with_physics(scl(seed), PHYSICS_STICKS, seed)
    speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1) / DT
    assert speeds.max() <= CAP_M_S * 1.03
    assert speeds.max() > 0.0


def test_a_run_is_exactly_the_same_again():
    first = run_with_physics(scl(3), PHYSICS_STICKS, seed=5)
    second = run_with_physics(scl(3), PHYSICS_STICKS, seed=5)
    np.testing.assert_array_equal(first, second)


@pytest.mark.parametrize("scene", ["rotation", "translation", None])
def test_scenes_without_weights_are_refused_naming_where_it_runs(scene):
    with pytest.raises(NoWeightsForSceneError, match="banana, cereal, cabinet, practice"):
        make_system("scl", scene=scene)
    with pytest.raises(NoWeightsForSceneError):
        system_identity("scl", scene)


def test_each_task_runs_its_own_weights_and_the_practice_scene_the_bananas(monkeypatch):
    asked = []

    def loader(task):
        asked.append(task)
        return random_map(0)

    monkeypatch.setattr(scl_system, "load_task_model", loader)
    for scene in ("banana", "cereal", "cabinet", "practice"):
        assert make_system("scl", scene=scene).identity == {
            "scl_weights": "banana",
            "scl_weights_sha256": random_map(0).digest,
            "scl_digest_method": "weights-sha256-v1",
        }
    assert asked == ["banana", "cereal", "cabinet", "banana"]
    # the hand-written systems have no weights: theirs is how a mode takes the stick after a switch
    stick = {"stick_after_switch": "waits-for-neutral"}
    assert system_identity("png", "banana") == make_system("png").identity == stick


def test_a_replay_with_other_weights_is_refused(monkeypatch):
    monkeypatch.setattr(scl_system, "load_task_model", lambda task: random_map(1))
    trial = SimpleNamespace(  # what a stored trial gives replay (server.replay.TrialFields)
        task="banana",
        system="scl",
        seed=0,
        modes=["scl"],
        scene_options={},
        settings={"start_noise": True, IDENTITY_SETTING: system_identity("scl", "banana")},
    )
    spec = ReplaySpec.of_trial(trial)
    records = [{"tick": 0}, {"tick": 1, "axes": [0.0, 1.0, 0.0], "buttons": []}]
    assert len(resimulate(spec, records)) == 2
    monkeypatch.setattr(scl_system, "load_task_model", lambda task: random_map(2))
    with pytest.raises(SystemChangedError, match=f"scl_weights_sha256 {random_map(1).digest}"):
        resimulate(spec, records)


def _trial_with_identity(identity):
    return SimpleNamespace(  # what a stored trial gives replay (server.replay.TrialFields)
        task="banana",
        system="scl",
        seed=0,
        modes=["scl"],
        scene_options={},
        settings={"start_noise": True, IDENTITY_SETTING: identity},
    )


def test_the_recorded_digest_is_the_weights_sha256_its_method_names(monkeypatch):
    """weights-sha256-v1, from its definition: SHA-256 over each layer's weight then
    bias, each the repr of its shape then its little-endian float32 bytes."""
    monkeypatch.setattr(scl_system, "load_task_model", lambda task: random_map(3))
    identity = system_identity("scl", "banana")
    assert identity["scl_digest_method"] == "weights-sha256-v1"
    digest = hashlib.sha256()
    for weight, bias in random_map(3).layers:
        for array in (weight, bias):
            digest.update(repr(array.shape).encode())
            digest.update(array.astype("<f4").tobytes())
    assert identity["scl_weights_sha256"] == digest.hexdigest()


RECORDS = [{"tick": 0}, {"tick": 1, "axes": [0.0, 1.0, 0.0], "buttons": []}]


def test_an_identity_recorded_before_the_method_was_stated_is_compared_as_v1(monkeypatch):
    """Trials recorded before the identity named its method hold weights-sha256-v1
    digests: their replay runs where the weights are the same, and is refused where
    they are not."""
    monkeypatch.setattr(scl_system, "load_task_model", lambda task: random_map(1))
    unstated = {"scl_weights": "banana", "scl_weights_sha256": random_map(1).digest}
    assert len(resimulate(ReplaySpec.of_trial(_trial_with_identity(unstated)), RECORDS)) == 2
    monkeypatch.setattr(scl_system, "load_task_model", lambda task: random_map(2))
    with pytest.raises(SystemChangedError, match=f"scl_weights_sha256 {random_map(1).digest}"):
        resimulate(ReplaySpec.of_trial(_trial_with_identity(unstated)), RECORDS)


def test_an_identity_of_a_digest_method_this_version_does_not_know_is_refused_in_words(monkeypatch):
    monkeypatch.setattr(scl_system, "load_task_model", lambda task: random_map(1))
    future = {**system_identity("scl", "banana"), "scl_digest_method": "weights-sha512-v2"}
    with pytest.raises(
        SystemChangedError,
        match=r"computed by the method 'weights-sha512-v2', which this version does not know"
        r" \(it computes weights-sha256-v1\)",
    ):
        resimulate(ReplaySpec.of_trial(_trial_with_identity(future)), RECORDS)
