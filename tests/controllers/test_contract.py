"""The control-system contract: validation, buttons and modes, speed caps, joint ranges.

Every system runs as it would in the banana task (SCL takes that task's weights;
the others are the same in every scene)."""

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from controllers import (
    MODES,
    SYSTEM_NAMES,
    ControlSettings,
    ControlSystem,
    InvalidInputError,
    JoystickSample,
    UnknownSystemError,
    make_system,
    system_modes,
)
from scenes import make_scene
from scenes.robot import HOME_Q_RAD, JOINT_SPEED_LIMIT_RAD_S
from server.teleop import Teleoperation
from tests.driving import FREE_SPACE_SCENE, hold, make_teleop, press, start

LINEAR_CAP_M_S, ANGULAR_CAP_RAD_S = 0.10, 0.6
RANGES_RAD = {1: 2.24, 3: 2.57, 5: 2.09}  # 0-based index of joints 2, 4, 6 -> half range
STILL = np.zeros(7)
TASK = "banana"
SWITCHING = [name for name in SYSTEM_NAMES if system_modes(name) == MODES]
ONE_MODE = [name for name in SYSTEM_NAMES if len(system_modes(name)) == 1]


def make(name: str, modes: tuple[str, ...] = MODES) -> ControlSystem:
    return make_system(name, modes=modes, scene=TASK)


def test_registry_lists_the_systems():
    assert SYSTEM_NAMES == ("cartesian", "png", "png-vel", "scl")
    assert ONE_MODE == ["scl"]
    with pytest.raises(UnknownSystemError, match="valid systems: cartesian, png, png-vel, scl"):
        make_system("scl2")


@pytest.mark.parametrize(
    "fields",
    [{"x": math.nan}, {"y": math.inf}, {"twist": 1.5}, {"x": -1.01}, {"y": "0.5"}, {"twist": True}],
)
def test_bad_axes_are_refused(fields):
    with pytest.raises(InvalidInputError, match="must be"):
        JoystickSample(**fields)


def test_unknown_buttons_are_refused():
    with pytest.raises(InvalidInputError, match="valid buttons: mode, open, close"):
        JoystickSample(buttons=frozenset({"fire"}))


@pytest.mark.parametrize("name", SYSTEM_NAMES)
@pytest.mark.parametrize(
    ("q", "qd", "dt"),
    [
        (np.r_[HOME_Q_RAD[:6], math.nan], STILL, 0.01),
        (HOME_Q_RAD[:6], STILL, 0.01),
        (HOME_Q_RAD, np.r_[STILL[:6], math.inf], 0.01),
        (HOME_Q_RAD, STILL, 0.0),
        (HOME_Q_RAD, STILL, math.nan),
        (HOME_Q_RAD, STILL, 0.5),
    ],
)
def test_bad_state_is_refused_and_changes_nothing(name, q, qd, dt):
    system, twin = make(name), make(name)
    for each in (system, twin):
        each.step(HOME_Q_RAD, STILL, JoystickSample(y=0.5), 0.01)
    before = (system.mode, system.mode_switches, system.reference.pos.copy(), system.theta_align_rad)
    with pytest.raises(InvalidInputError):
        system.step(q, qd, JoystickSample(y=1.0, buttons=frozenset({"mode", "close"})), dt)
    after = (system.mode, system.mode_switches, system.reference.pos.copy(), system.theta_align_rad)
    assert after[:2] == before[:2]
    np.testing.assert_array_equal(after[2], before[2])
    assert after[3] == before[3]
    # and it goes on as the twin that never saw the refused tick
    sample = JoystickSample(x=0.3, y=1.0)
    ours, theirs = system.step(HOME_Q_RAD, STILL, sample, 0.01), twin.step(HOME_Q_RAD, STILL, sample, 0.01)
    np.testing.assert_array_equal(ours.qd_rad_s, theirs.qd_rad_s)
    assert ours.gripper == theirs.gripper


@pytest.mark.parametrize("name", SWITCHING)
def test_mode_switches_once_per_press_and_is_counted(name):
    system = make(name)
    held = JoystickSample(buttons=frozenset({"mode"}))
    for _ in range(10):  # held down for 10 ticks: one press
        system.step(HOME_Q_RAD, STILL, held, 0.01)
    assert (system.mode, system.mode_switches) == ("rotation", 1)
    system.step(HOME_Q_RAD, STILL, JoystickSample(), 0.01)
    status = system.step(HOME_Q_RAD, STILL, held, 0.01).status
    assert (status.mode, status.mode_switches) == ("translation", 2)
    system.reset(HOME_Q_RAD)
    assert (system.mode, system.mode_switches) == ("translation", 0)


@pytest.mark.parametrize("name", SWITCHING)
def test_after_a_switch_the_stick_counts_once_it_has_been_at_neutral(name):
    """Issue 18: a press made while the stick is held counts; the new mode then
    ignores the stick (no motion: the tool holds, not a neutral stick's command)
    until a sample at neutral. Nobody at the stick is not neutral; a second press
    while it waits switches back, and that mode waits too."""
    system = make(name)
    tilted = JoystickSample(x=0.4, y=0.8, twist=-0.3)
    press_tilted = JoystickSample(x=0.4, y=0.8, twist=-0.3, buttons=frozenset({"mode"}))
    for sample in (tilted, press_tilted, tilted, JoystickSample(present=False), tilted):
        status = system.step(HOME_Q_RAD, STILL, sample, 0.01).status
    assert (status.mode, status.mode_switches, status.waits_for_neutral) == ("rotation", 1, True)
    assert system.reference.pos.tolist() == system.tool.pinch.tolist(), "the tool held where it was"
    status = system.step(HOME_Q_RAD, STILL, press_tilted, 0.01).status
    assert (status.mode, status.mode_switches, status.waits_for_neutral) == ("translation", 2, True)
    status = system.step(HOME_Q_RAD, STILL, JoystickSample(), 0.01).status
    assert not status.waits_for_neutral
    system.step(HOME_Q_RAD, STILL, tilted, 0.01)
    assert system.reference.pos.tolist() != system.tool.pinch.tolist(), "the stick drives again"


@pytest.mark.parametrize(("modes", "only"), [(("translation",), "translation"), (("rotation",), "rotation")])
def test_restricted_systems_stay_in_their_mode(modes, only):
    system = make_system("png", modes=modes)
    assert system.mode == only
    for _ in range(3):
        system.step(HOME_Q_RAD, STILL, JoystickSample(buttons=frozenset({"mode"})), 0.01)
        system.step(HOME_Q_RAD, STILL, JoystickSample(), 0.01)
    assert (system.mode, system.mode_switches) == (only, 0)


@pytest.mark.parametrize("name", ONE_MODE)
def test_a_system_without_modes_ignores_the_mode_button(name):
    system = make(name)
    (only,) = system_modes(name)
    for _ in range(3):
        status = system.step(
            HOME_Q_RAD, STILL, JoystickSample(y=0.5, buttons=frozenset({"mode"})), 0.01
        ).status
        assert (status.mode, status.mode_switches, status.waits_for_neutral) == (only, 0, False)
        system.step(HOME_Q_RAD, STILL, JoystickSample(), 0.01)
    assert make(name, modes=(only,)).modes == (only,)


@pytest.mark.parametrize("name", ONE_MODE)
@pytest.mark.parametrize("modes", [("translation",), ("rotation",), ("rotation", "translation")])
def test_a_system_without_modes_refuses_an_ablation(name, modes):
    with pytest.raises(InvalidInputError, match="no modes to restrict"):
        make(name, modes=modes)


def test_bad_modes_are_refused():
    with pytest.raises(InvalidInputError, match="modes must be"):
        make_system("png", modes=("translation", "spin"))
    with pytest.raises(InvalidInputError):
        make_system("cartesian", modes=())


@pytest.mark.parametrize("name", SYSTEM_NAMES)
def test_gripper_buttons(name):
    system = make(name)
    command = system.step(HOME_Q_RAD, STILL, JoystickSample(), 0.01)
    assert command.gripper == 0.0
    command = system.step(HOME_Q_RAD, STILL, JoystickSample(buttons=frozenset({"close"})), 0.01)
    assert command.gripper == 1.0
    command = system.step(HOME_Q_RAD, STILL, JoystickSample(), 0.01)
    assert command.gripper == 1.0, "the gripper stays closed after the press"
    command = system.step(HOME_Q_RAD, STILL, JoystickSample(buttons=frozenset({"open"})), 0.01)
    assert command.gripper == 0.0


def test_bad_settings_are_refused():
    with pytest.raises(InvalidInputError, match="linear_speed_m_s must be a positive number"):
        ControlSettings(linear_speed_m_s=-0.1)
    with pytest.raises(InvalidInputError):
        ControlSettings(alpha_rad=math.nan)


def test_overlays():
    png = make_system("png")
    names = [o.name for o in png.step(HOME_Q_RAD, STILL, JoystickSample(), 0.01).status.overlays]
    assert names == ["pointing"]
    command = png.step(HOME_Q_RAD, STILL, JoystickSample(y=0.5, buttons=frozenset({"mode"})), 0.01)
    overlays = {o.name: o for o in command.status.overlays}
    assert set(overlays) == {"pointing", "rotation_goal"}
    np.testing.assert_allclose(overlays["rotation_goal"].origin, command.status.pinch_pos)
    assert make_system("cartesian").status().overlays == ()


sticks = st.builds(
    JoystickSample,
    x=st.floats(-1, 1),
    y=st.floats(-1, 1),
    twist=st.floats(-1, 1),
    buttons=st.sampled_from([frozenset(), frozenset({"mode"})]),
)


HAND_OVERS = [
    JoystickSample(y=1.0),
    JoystickSample(x=-1.0, y=-1.0, twist=1.0),
    JoystickSample(x=1.0, buttons=frozenset({"mode"})),
    JoystickSample(x=-1.0, y=1.0),
    JoystickSample(twist=-1.0, buttons=frozenset({"mode"})),
]
"""Full-stick motions handing over to each other, with reversals and mode switches."""


@given(
    name=st.sampled_from(SYSTEM_NAMES),
    phases=st.lists(sticks, min_size=3, max_size=6),
    seed=st.integers(0, 999),
)
@example(name="cartesian", phases=HAND_OVERS, seed=7)
@example(name="png", phases=HAND_OVERS, seed=7)
@example(name="png-vel", phases=HAND_OVERS, seed=7)
@example(name="scl", phases=HAND_OVERS, seed=7)
def test_speed_caps_and_joint_ranges_hold_under_any_input(name, phases, seed):
    teleop = Teleoperation(make_scene(FREE_SPACE_SCENE), make(name))
    start(teleop, seed)
    positions = [teleop.snapshot(teleop.scene.observe()).pinch_pos]
    system, dt = teleop.system, teleop.control_dt_s
    for phase in phases:
        for tick in range(60):
            sample = phase if tick == 0 else JoystickSample(x=phase.x, y=phase.y, twist=phase.twist)
            if tick == 1 and "mode" in phase.buttons:
                # the new mode takes the stick once it has been at neutral: a tick of it,
                # so that the phase's stick drives the new mode
                sample = JoystickSample()
            q, qd = teleop.scene.arm_q, teleop.scene.arm_qd
            command = system.step(q, qd, sample, dt)
            # commanded: the tool twist within the caps (to the damped solution's
            # precision), joints within their speed limits and ranges
            twist = system.tool.jacobian @ command.qd_rad_s
            assert np.linalg.norm(twist[:3]) <= LINEAR_CAP_M_S * 1.01
            assert np.linalg.norm(twist[3:]) <= ANGULAR_CAP_RAD_S * 1.01
            assert np.all(np.abs(command.qd_rad_s) <= JOINT_SPEED_LIMIT_RAD_S * (1 + 1e-9))
            for joint, half in RANGES_RAD.items():
                assert abs(q[joint] + command.qd_rad_s[joint] * dt) <= half
            teleop.scene.apply_joint_velocity(command.qd_rad_s, dt)
            teleop.scene.step(teleop.substeps)
            now = teleop.snapshot(teleop.scene.observe())
            for joint, half in RANGES_RAD.items():
                assert abs(now.q[joint]) <= half
            positions.append(now.pinch_pos)
    # Measured with physics, over every tick: within 3 % of the cap (issue 8), as
    # one motion hands over to another and the joints reverse (measured: 0.8 %
    # at most over 450 random sequences; it was 21 % before the servo's
    # acceleration feed-forward).
    speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1) / dt
    assert speeds.max() <= LINEAR_CAP_M_S * 1.03


def test_a_long_push_stops_inside_the_ranges():
    """Forward until the arm is fully stretched: no joint passes its range."""
    teleop = make_teleop("png")
    start(teleop, seed=4)
    ticks = hold(teleop, JoystickSample(y=1.0), 8.0) + hold(teleop, JoystickSample(twist=-1.0), 6.0)
    press(teleop, "mode")
    ticks += hold(teleop, JoystickSample(y=1.0, x=1.0), 4.0)
    for joint, half in RANGES_RAD.items():
        assert max(abs(t.q[joint]) for t in ticks) <= half
