"""A study's consent contact (study.participants.consent_contact, issue 18 item 16):
set by an experimenter, audited like every experimenter's change, refused with a
reason and nothing changed for bad input; until it is set no participant who has not
consented can do a step. SQLite and PostgreSQL."""

from __future__ import annotations

import pytest
from sqlmodel import select

from study.participants.closing import close_study
from study.participants.consent_contact import set_contact
from study.participants.enrolment import create_study
from study.participants.participant_state import StudyNotOpenError
from study.participants.progress import complete_step, start_trial
from study.storage.tables import CONTACT_MAX, AuditEntry, Study, utc_now
from tests.lab import LAB_CONTACT
from tests.study.test_progress import SHORT, SYSTEMS

ACTOR = "cli:tester"


@pytest.fixture
def made(session):
    """A study made without a contact, and its one participant."""
    study, (participant,) = create_study(session, SHORT, 1, known_systems=SYSTEMS, seed=8, actor=ACTOR)
    return study, participant


def contact_entries(session) -> list[AuditEntry]:
    return list(session.exec(select(AuditEntry).where(AuditEntry.action == "study.contact")))


def test_a_study_without_a_contact_lets_nobody_begin_and_stores_nothing(session, made):
    _study, participant = made
    with pytest.raises(StudyNotOpenError, match="not open yet"):
        complete_step(session, participant, "welcome", {})
    session.refresh(participant)
    assert (participant.step, participant.status, participant.last_seen_at) == (0, "enrolled", None)


def test_setting_the_contact_opens_the_links_and_is_audited_with_before_and_after(session, made):
    study, participant = made
    set_contact(session, study, f"  {LAB_CONTACT} ", actor=ACTOR)
    assert session.get(Study, study.id).contact == LAB_CONTACT  # trimmed
    complete_step(session, participant, "welcome", {})
    complete_step(session, participant, "consent", {"consent": True})
    set_contact(session, study, "Prof B. Other, b.other@lab.example", actor=ACTOR)
    entries = contact_entries(session)
    assert [(e.actor, e.study_id, e.before, e.after) for e in entries] == [
        (ACTOR, study.id, {"contact": None}, {"contact": LAB_CONTACT}),
        (ACTOR, study.id, {"contact": LAB_CONTACT}, {"contact": "Prof B. Other, b.other@lab.example"}),
    ]


def test_the_same_contact_again_stores_nothing(session, made):
    study, _ = made
    set_contact(session, study, LAB_CONTACT, actor=ACTOR)
    set_contact(session, study, LAB_CONTACT, actor=ACTOR)
    assert len(contact_entries(session)) == 1


BAD_CONTACTS = [
    ("", "1 to 300 characters"),
    ("   \t ", "1 to 300 characters"),
    ("x" * (CONTACT_MAX + 1), "got 301"),
    ("Dr A. Person\x00", "U+0000"),
    ("Dr A. Person\x1b[31m", "U+001B"),
    ("Dr A. \u202eadmin@lab.example", "U+202E"),
    ("Dr A. Person\na.person@lab.example", "one line"),
    (None, "1 to 300 characters"),
]
"""Contacts refused, and what the refusal says (one test walks them all: one database each)."""


def test_a_bad_contact_is_refused_with_why_and_changes_nothing(session, made):
    study, participant = made
    for text, said in BAD_CONTACTS:
        with pytest.raises(ValueError, match="contact") as refused:
            set_contact(session, study, text, actor=ACTOR)
        assert said in str(refused.value), text
    session.expire_all()
    assert session.get(Study, study.id).contact is None
    assert contact_entries(session) == []
    with pytest.raises(StudyNotOpenError):
        complete_step(session, participant, "welcome", {})


def test_a_contact_of_the_longest_length_is_taken(session, made):
    study, _ = made
    set_contact(session, study, "x" * CONTACT_MAX, actor=ACTOR)
    session.expire_all()
    assert session.get(Study, study.id).contact == "x" * CONTACT_MAX


def test_a_closed_studys_contact_stays(session, made):
    study, _ = made
    close_study(session, study, actor=ACTOR)
    with pytest.raises(ValueError, match="closed"):
        set_contact(session, study, LAB_CONTACT, actor=ACTOR)
    assert contact_entries(session) == []


def test_a_participant_who_consented_before_studies_had_a_contact_goes_on(session, made):
    """A study migrated from before 0005 has no contact; those who consented then go on."""
    _study, participant = made
    participant.step, participant.status, participant.consented_at = 2, "active", utc_now()
    session.add(participant)
    session.commit()
    complete_step(session, participant, "about-you", {})
    assert participant.step == 3


def test_a_study_created_with_a_contact_says_it_in_its_audit_entry(session):
    _study, (participant,) = create_study(
        session, SHORT, 1, known_systems=SYSTEMS, seed=9, actor=ACTOR, contact=LAB_CONTACT
    )
    (created,) = session.exec(select(AuditEntry).where(AuditEntry.action == "study.create"))
    assert created.after["contact"] == LAB_CONTACT
    complete_step(session, participant, "welcome", {})
    with pytest.raises(ValueError, match="contact"):
        create_study(session, SHORT, 1, known_systems=SYSTEMS, contact="two\nlines")
    assert len(session.exec(select(Study)).all()) == 1


def test_no_trial_starts_for_a_participant_of_a_study_without_a_contact(session, made):
    _, participant = made
    with pytest.raises(StudyNotOpenError):
        start_trial(session, participant, "b1-tutorial")
