"""Creating studies and enrolling participants: the preset's snapshot, Latin-square
slots handed out in turn, a leaver's slot going to the next participant, task orders,
secret tokens. Every test runs on SQLite and PostgreSQL (the ``engine`` fixture)."""

import itertools
import threading
from collections import Counter

import pytest
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session, func, select

from study.errors import PresetError, UnknownPresetError
from study.participants.enrolment import (
    EnrolmentError,
    create_study,
    enrol,
    enrol_many,
    exclude,
    free_slots,
    release_slot,
    withdraw,
)
from study.participants.progress import complete_step, start_trial
from study.protocol.presets import Preset, load_preset
from study.storage.tables import Participant, Study, utc_now
from tests.lab import LAB_CONTACT

KNOWN = ("png", "png-vel", "cartesian", "scl")
"""The systems implemented (controllers.SYSTEM_NAMES; the study package does not import it)."""
ROTATION_SYSTEMS = ("png", "png-vel", "cartesian")
"""The rotation study's systems."""


def count(session, table):
    return session.exec(select(func.count()).select_from(table)).one()


def test_a_study_stores_the_preset_as_used_and_its_settings(engine):
    with Session(engine) as session:
        study, participants = create_study(session, "paper-user-study", 2, known_systems=KNOWN, seed=7)
        stored = Preset.from_protocol(study.protocol)
        expected = load_preset("paper-user-study")
        assert stored == expected
        assert stored.system_names == ("png", "cartesian", "scl")
        assert stored.system("scl").modes == ["scl"]
        assert study.preset == "paper-user-study"
        assert study.preset_version == expected.version
        assert study.settings["alpha_deg"] == expected.settings.alpha_deg
        assert study.settings["trial_time_limit_s"] == expected.settings.trial_time_limit_s
        assert study.settings["pause_threshold_s"] == expected.settings.pause_threshold_s
        assert study.settings["task_order"] == expected.task_order
        assert study.seed == 7
        assert all(p.preset_version == expected.version for p in participants)


def test_codes_count_up_and_tokens_are_secret_and_distinct(engine):
    with Session(engine) as session:
        _, participants = create_study(session, "paper-rotation-study", 12, known_systems=KNOWN)
        assert [p.code for p in participants] == [f"P{n:02d}" for n in range(1, 13)]
        tokens = [p.token for p in participants]
        assert len(set(tokens)) == len(tokens)
        # token_urlsafe(24): 24 random bytes, 32 URL-safe characters (>= 128 bits asked)
        assert all(len(token) == 32 and token.isascii() and "/" not in token for token in tokens)


def test_slots_are_handed_out_in_turn_and_six_participants_meet_every_order_of_three(engine):
    with Session(engine) as session:
        study, participants = create_study(session, "paper-rotation-study", 6, known_systems=KNOWN)
        assert [p.slot for p in participants] == list(range(6))
        assert study.next_slot == 6
        orders = [tuple(p.system_order) for p in participants]
        assert sorted(orders) == sorted(itertools.permutations(ROTATION_SYSTEMS))
        for position in range(3):
            assert Counter(order[position] for order in orders) == dict.fromkeys(ROTATION_SYSTEMS, 2)


def test_two_systems_alternate_their_order(engine):
    with Session(engine) as session:
        _, participants = create_study(session, "paper-translation-study", 4, known_systems=KNOWN)
        first = [p.system_order[0] for p in participants]
        assert Counter(first) == {"png": 2, "cartesian": 2}
        assert all(a != b for a, b in itertools.pairwise(first))


def test_a_withdrawn_participants_slot_goes_to_the_next_one(engine):
    with Session(engine) as session:
        study, (_, p2, _) = create_study(session, "paper-rotation-study", 3, known_systems=KNOWN)
        withdraw(session, p2)
        assert free_slots(session, study) == [1]
        p4 = enrol(session, study)
        assert (p4.code, p4.slot, p4.system_order) == ("P04", 1, p2.system_order)
        assert free_slots(session, study) == []
        p5 = enrol(session, study)
        assert p5.slot == 3
        assert study.next_slot == 4


def test_freed_slots_are_taken_lowest_first_and_a_slot_freed_twice_is_free_again(engine):
    with Session(engine) as session:
        study, (p1, _, p3) = create_study(session, "paper-rotation-study", 3, known_systems=KNOWN)
        exclude(session, p3)
        withdraw(session, p1)
        p4 = enrol(session, study)
        assert p4.slot == 0
        withdraw(session, p4)
        assert free_slots(session, study) == [0, 2]
        assert [enrol(session, study).slot for _ in range(3)] == [0, 2, 3]


def test_leaving_ends_a_running_trial_as_abandoned(engine):
    with Session(engine) as session:
        _, (participant,) = create_study(
            session, "paper-rotation-study", 1, known_systems=KNOWN, contact=LAB_CONTACT
        )
        opening = {"welcome": {}, "consent": {"consent": True}, "about-you": {}, "joystick": {}}
        for key, body in opening.items():
            complete_step(session, participant, key, body)
        trial = start_trial(session, participant, "b1-tutorial")
        withdraw(session, participant)
        session.refresh(trial)
        assert (participant.status, trial.outcome) == ("withdrawn", "abandoned")
        assert trial.ended_at is not None
        assert trial.outcome_reason


def test_leaving_twice_is_refused_and_changes_nothing(engine):
    with Session(engine) as session:
        _, (participant,) = create_study(session, "paper-rotation-study", 1, known_systems=KNOWN)
        withdraw(session, participant)
        with pytest.raises(EnrolmentError, match="already withdrawn"):
            exclude(session, participant)
        session.refresh(participant)
        assert participant.status == "withdrawn"
        with pytest.raises(EnrolmentError, match="withdrawn, excluded"):
            release_slot(session, participant, "finished")


def test_task_orders_follow_the_paper_or_a_shuffle_fixed_by_the_studys_seed(engine):
    paper = load_preset("paper-user-study")
    shuffled = paper.model_copy(update={"task_order": "shuffled"})
    with Session(engine) as session:
        _, in_paper_order = create_study(session, paper, 3, known_systems=KNOWN)
        assert all(p.task_order == list(paper.task_names) for p in in_paper_order)
        _, first = create_study(session, shuffled, 12, known_systems=KNOWN, seed=11)
        _, again = create_study(session, shuffled, 12, known_systems=KNOWN, seed=11)
        assert all(sorted(p.task_order) == sorted(paper.task_names) for p in first)
        assert len({tuple(p.task_order) for p in first}) > 1
        assert [p.task_order for p in first] == [p.task_order for p in again]


def test_a_preset_with_a_system_not_known_stores_nothing(engine):
    with Session(engine) as session:
        with pytest.raises(
            PresetError, match=r"unknown system 'scl'; valid systems: cartesian, png, png-vel"
        ):
            create_study(session, "paper-user-study", 2, known_systems=ROTATION_SYSTEMS)
        assert count(session, Study) == 0
        assert count(session, Participant) == 0


def test_an_unknown_preset_or_bad_numbers_store_nothing(engine):
    with Session(engine) as session:
        with pytest.raises(UnknownPresetError, match="paper-user-study"):
            create_study(session, "no-such-preset", 2, known_systems=KNOWN)
        for participants in (-1, 1001, "2", 2.0, True, None):
            with pytest.raises(EnrolmentError, match="from 0 to 1000"):
                create_study(session, "paper-user-study", participants, known_systems=KNOWN)
        with pytest.raises(EnrolmentError, match="seed"):
            create_study(session, "paper-user-study", 1, known_systems=KNOWN, seed=2**63)
        assert count(session, Study) == 0
        assert count(session, Participant) == 0


def test_a_closed_study_takes_no_one(engine):
    with Session(engine) as session:
        study, _ = create_study(session, "paper-user-study", 1, known_systems=KNOWN)
        study.closed_at = utc_now()
        session.add(study)
        session.commit()
        with pytest.raises(EnrolmentError, match="closed"):
            enrol(session, study)
        assert count(session, Participant) == 1


def test_enrolling_several_stores_all_of_them_or_none(engine, monkeypatch):
    with Session(engine) as session:
        study, _ = create_study(session, "paper-rotation-study", 1, known_systems=KNOWN)
        assert [p.slot for p in enrol_many(session, study, 3)] == [1, 2, 3]
        for participants in (0, -1, "2", 2.0, True):
            with pytest.raises(EnrolmentError, match="from 1 to 1000"):
                enrol_many(session, study, participants)
        monkeypatch.setattr("secrets.token_urlsafe", lambda nbytes: "the-same-token-twice")
        with pytest.raises(IntegrityError):
            enrol_many(session, study, 2)
        session.refresh(study)
        assert (count(session, Participant), study.next_slot) == (4, 4)
        monkeypatch.undo()
        study.closed_at = utc_now()
        session.add(study)
        session.commit()
        with pytest.raises(EnrolmentError, match="closed"):
            enrol_many(session, study, 2)
        assert count(session, Participant) == 4


def test_enrolments_at_once_get_distinct_codes_and_slots(engine):
    with Session(engine) as session:
        study, _ = create_study(session, "paper-rotation-study", 0, known_systems=KNOWN)
        study_id = study.id
    errors: list[BaseException] = []

    def enrol_four() -> None:
        try:
            with Session(engine) as own:
                mine = own.get(Study, study_id)
                for _ in range(4):
                    enrol(own, mine)
        except BaseException as error:
            errors.append(error)

    threads = [threading.Thread(target=enrol_four) for _ in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    with Session(engine) as session:
        participants = session.exec(select(Participant).where(Participant.study_id == study_id)).all()
        assert sorted(p.code for p in participants) == [f"P{n:02d}" for n in range(1, 13)]
        assert sorted(p.slot for p in participants) == list(range(12))
