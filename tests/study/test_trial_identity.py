"""A trial records what its control system depends on besides its settings (SCL's
weights), so a replay can tell when they changed."""

from sqlmodel import Session

from study.participants.enrolment import create_study
from study.participants.progress import complete_step, start_trial
from study.participants.trials import IDENTITY_SETTING
from tests.lab import LAB_CONTACT

SYSTEMS = ("png", "png-vel", "cartesian", "scl")
OPENING = {"welcome": {}, "consent": {"consent": True}, "about-you": {}, "joystick": {}}


def identify(system: str, scene: str) -> dict[str, str]:
    """A stand-in for controllers.system_identity: something for scl only."""
    return {"weights": f"{scene} weights"} if system == "scl" else {}


def first_tutorial(engine, first_system: str, **start):
    with Session(engine) as session:
        _, participants = create_study(
            session, "paper-user-study", 6, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=1
        )
        participant = next(p for p in participants if p.system_order[0] == first_system)
        for key, body in OPENING.items():
            complete_step(session, participant, key, body)
        trial = start_trial(session, participant, "b1-tutorial", **start)
        return trial.task, dict(trial.settings)


def test_the_identity_is_stored_with_the_trials_settings(engine):
    scene, settings = first_tutorial(engine, "scl", identify=identify)
    assert scene == "practice"
    assert settings[IDENTITY_SETTING] == {"weights": "practice weights"}
    assert "alpha_rad" in settings, "beside the settings, not instead of them"


def test_nothing_is_stored_when_the_system_depends_on_nothing_else_or_nobody_asks(engine):
    _, settings = first_tutorial(engine, "png", identify=identify)
    assert IDENTITY_SETTING not in settings
    _, settings = first_tutorial(engine, "scl")
    assert IDENTITY_SETTING not in settings
