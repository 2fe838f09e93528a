"""Studies and their participants: creating a study from a preset, enrolling people
into it, and taking them out of it (withdrawn, excluded).

A participant's system order is the Latin-square row of their *slot*
(:func:`study.protocol.counterbalance.order_for_slot`). Slots are handed out from the
study's counter (``Study.next_slot``: 0, 1, 2, …), except that the slot of a
withdrawn or excluded participant goes to the next one enrolled: the freed
slot handed out first (the lowest) is taken first. A slot is free when every
participant who has held it has left the study.

Every function here that writes is one transaction: it commits when it
succeeds and rolls back, storing nothing, when it fails. Given an ``actor`` (an
experimenter, or a name such as "cli:alice"), it writes its audit entry
(:func:`study.accounts.audit.record`) in that same transaction.
"""

from __future__ import annotations

import hashlib
import random
import secrets
from collections.abc import Collection
from typing import Literal

import sqlalchemy as sa
from sqlmodel import Session, col, func, select

from study.accounts.audit import record
from study.errors import StudyError
from study.free_text import check_free_text
from study.participants.actions import hold_participant
from study.participants.consent_contact import checked_contact
from study.protocol.counterbalance import order_for_slot
from study.protocol.presets import Preset, load_preset
from study.storage.tables import Experimenter, Participant, Study, Trial, utc_now
from study.storage.transaction import committed, lock_study

SEED_LIMIT = 2**63
"""Seeds are stored as BIGINT (signed 64 bits): 0 ≤ seed < 2**63."""

TOKEN_BYTES = 24
"""A link token's randomness: secrets.token_urlsafe(24) is 192 bits (the issue asks ≥ 128)."""

MAX_PARTICIPANTS = 1000
"""Most participants made at once by :func:`create_study` or :func:`enrol_many` (a lab study has tens)."""

LEFT_STATUSES = ("withdrawn", "excluded")
"""A participant in one of these has left the study, and their slot is free."""

LEAVING_REASONS = {"withdrawn": "the participant withdrew", "excluded": "the participant was excluded"}
"""The outcome reason of a trial still running when its participant leaves."""


class EnrolmentError(StudyError, ValueError):
    """A study or participant change that cannot be made; the message says what can."""


def derive_seed(study_seed: int, *parts: object) -> int:
    """A seed in [0, 2**63) that is a fixed function of the study's seed and ``parts``
    (a participant's code, a step key, an attempt): the same inputs give the same
    seed on every machine and Python version (BLAKE2b, not ``hash``)."""
    text = "/".join(str(part) for part in (study_seed, *parts))
    digest = hashlib.blake2b(text.encode(), digest_size=8).digest()
    return int.from_bytes(digest, "big") % SEED_LIMIT


def create_study(
    session: Session,
    preset: str | Preset,
    participants: int,
    *,
    known_systems: Collection[str],
    name: str | None = None,
    seed: int | None = None,
    actor: Experimenter | str | None = None,
    demo: bool = False,
    contact: str | None = None,
) -> tuple[Study, list[Participant]]:
    """A new study run from ``preset`` (a built-in preset's name, or a loaded one) with
    ``participants`` people enrolled.

    ``known_systems`` are the systems that exist (``controllers.SYSTEM_NAMES``):
    the preset's others are left out (:meth:`Preset.usable`). The study stores
    the preset as used, so a later edit of its file changes nothing here.
    ``seed`` (default: drawn at random) fixes every shuffle and scene seed.
    Audited (given an ``actor``) as ``study.create`` and a ``participant.add`` per
    participant. ``demo`` marks a study of simulated participants (``pointandgo
    demo-study``), in the same transaction. ``contact``: the consent page's
    (:func:`study.participants.consent_contact.checked_contact`); without one the
    study's links do not open until an experimenter sets it.
    """
    check_free_text("name", name)
    contact = None if contact is None else checked_contact(contact)
    loaded = load_preset(preset) if isinstance(preset, str) else preset
    usable = loaded.usable(known_systems)
    _check_count(participants, low=0)
    if seed is None:
        seed = secrets.randbelow(SEED_LIMIT)
    elif isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT:
        raise EnrolmentError(f"seed: a whole number from 0 to 2**63 - 1, got {seed!r}")
    created = utc_now()
    study = Study(
        name=name or f"{usable.title}, {created:%Y-%m-%d %H:%M} UTC",
        preset=usable.name,
        preset_version=usable.version,
        protocol=usable.protocol(),
        settings={**usable.settings.model_dump(mode="json"), "task_order": usable.task_order},
        seed=seed,
        created_at=created,
        demo=demo,
        contact=contact,
    )
    with committed(session):
        session.add(study)
        session.flush()
        enrolled = [_enrol(session, study, usable) for _ in range(participants)]
        if actor is not None:
            after = (
                {
                    "name": study.name,
                    "preset": study.preset,
                    "preset_version": study.preset_version,
                    "settings": study.settings,
                    "participants": len(enrolled),
                }
                | ({"demo": True} if demo else {})
                | ({"contact": contact} if contact is not None else {})
            )
            record(session, actor=actor, action="study.create", study_id=study.id, after=after)
            _audit_added(session, actor, enrolled)
    return study, enrolled


def enrol(session: Session, study: Study) -> Participant:
    """A new participant of ``study``: the next code (P01, P02, …), a secret token,
    a slot (a freed one first, else the counter's next) and its system order."""
    (participant,) = enrol_many(session, study, 1)
    return participant


def enrol_many(
    session: Session, study: Study, participants: int, *, actor: Experimenter | str | None = None
) -> list[Participant]:
    """``participants`` new participants of ``study``, as :func:`enrol`, in one
    transaction: all of them or (on an error) none. Audited (given an ``actor``) as a
    ``participant.add`` per participant."""
    _check_count(participants, low=1)
    with committed(session):
        lock_study(session, study)
        if study.closed_at is not None:
            raise EnrolmentError(f"study {study.id} ({study.name}) is closed: it takes no new participants")
        preset = Preset.from_protocol(study.protocol)
        enrolled = [_enrol(session, study, preset) for _ in range(participants)]
        if actor is not None:
            _audit_added(session, actor, enrolled)
    return enrolled


def withdraw(
    session: Session, participant: Participant, *, actor: Experimenter | str | None = None
) -> Participant:
    """The participant withdrew: their slot goes to the next participant enrolled."""
    return release_slot(session, participant, "withdrawn", actor=actor)


def exclude(
    session: Session, participant: Participant, *, actor: Experimenter | str | None = None
) -> Participant:
    """The experimenter excluded the participant: their slot goes to the next one enrolled."""
    return release_slot(session, participant, "excluded", actor=actor)


def release_slot(
    session: Session,
    participant: Participant,
    status: Literal["withdrawn", "excluded"],
    *,
    actor: Experimenter | str | None = None,
    reason: str | None = None,
) -> Participant:
    """Take ``participant`` out of their study with ``status``; a trial of theirs still
    running ends as abandoned. What they have done so far stays stored. Audited
    (given an ``actor``) as ``participant.withdraw`` or ``participant.exclude``, with
    the status before and after, the trials it ended and ``reason``."""
    if status not in LEFT_STATUSES:
        raise EnrolmentError(f"status: one of {', '.join(LEFT_STATUSES)}, got {status!r}")
    check_free_text("reason", reason)
    with committed(session):
        hold_participant(session, participant)
        now = utc_now()
        if participant.status in LEFT_STATUSES:
            raise EnrolmentError(
                f"participant {participant.code} is already {participant.status}; "
                f"only an enrolled, active or finished participant can be {status}"
            )
        running = list(
            session.exec(
                select(Trial.id).where(
                    col(Trial.participant_id) == participant.id, col(Trial.outcome) == "running"
                )
            )
        )
        session.execute(
            sa.update(Trial)
            .where(col(Trial.participant_id) == participant.id, col(Trial.outcome) == "running")
            .values(outcome="abandoned", outcome_reason=LEAVING_REASONS[status], ended_at=now)
        )
        before = {"status": participant.status}
        participant.status = status
        session.add(participant)
        if actor is not None:
            action = "participant.withdraw" if status == "withdrawn" else "participant.exclude"
            after = {"status": status, "abandoned_trials": running}
            record(
                session,
                actor=actor,
                action=action,
                study_id=participant.study_id,
                participant=participant,
                before=before,
                after=after,
                reason=reason,
            )
    return participant


def study_by_id(session: Session, study_id: int) -> Study:
    """The study with ``study_id``; the error lists the studies there are."""
    study = session.get(Study, study_id)
    if study is None:
        ids = [str(found) for found in session.exec(select(Study.id).order_by(col(Study.id)))]
        raise EnrolmentError(f"no study has id {study_id}; the studies: {', '.join(ids) or 'none yet'}")
    return study


def participant_by_code(session: Session, study: Study, code: str) -> Participant:
    """The participant of ``study`` with ``code`` ("P01"); the error lists the codes there are."""
    participants = session.exec(
        select(Participant).where(col(Participant.study_id) == study.id).order_by(col(Participant.id))
    ).all()
    for participant in participants:
        if participant.code == code:
            return participant
    codes = ", ".join(participant.code for participant in participants) or "none yet"
    raise EnrolmentError(f"study {study.id} has no participant {code!r}; its participants: {codes}")


def free_slots(session: Session, study: Study) -> list[int]:
    """The slots of ``study`` that participants who left hold and nobody else does, lowest first."""
    held = select(Participant.slot).where(
        col(Participant.study_id) == study.id, col(Participant.status).not_in(LEFT_STATUSES)
    )
    freed = (
        select(Participant.slot)
        .where(
            col(Participant.study_id) == study.id,
            col(Participant.status).in_(LEFT_STATUSES),
            col(Participant.slot).not_in(held),
        )
        .distinct()
        .order_by(col(Participant.slot))
    )
    return list(session.exec(freed))


def _check_count(participants: int, *, low: int) -> None:
    whole = isinstance(participants, int) and not isinstance(participants, bool)
    if not whole or not low <= participants <= MAX_PARTICIPANTS:
        raise EnrolmentError(
            f"participants: a whole number from {low} to {MAX_PARTICIPANTS}, got {participants!r}"
        )


def _enrol(session: Session, study: Study, preset: Preset) -> Participant:
    assert study.id is not None  # flushed
    freed = free_slots(session, study)
    if freed:
        slot = freed[0]
    else:
        slot = study.next_slot
        study.next_slot = slot + 1
        session.add(study)
    enrolled = session.exec(select(func.count()).where(col(Participant.study_id) == study.id)).one()
    code = f"P{enrolled + 1:02d}"
    tasks = tasks_for(study, preset, code)
    participant = Participant(
        study_id=study.id,
        preset_version=study.preset_version,
        code=code,
        token=secrets.token_urlsafe(TOKEN_BYTES),
        slot=slot,
        system_order=order_for_slot(preset.system_names, slot),
        task_order=tasks,
    )
    session.add(participant)
    session.flush()
    return participant


def tasks_for(study: Study, preset: Preset, code: str) -> list[str]:
    """The task order of participant ``code``: the preset's, or ("shuffled") one drawn
    from the study's seed and the code."""
    tasks = list(preset.task_names)
    if preset.task_order == "shuffled":
        random.Random(derive_seed(study.seed, "task-order", code)).shuffle(tasks)
    return tasks


def _audit_added(session: Session, actor: Experimenter | str, enrolled: list[Participant]) -> None:
    for participant in enrolled:
        after = {"code": participant.code, "slot": participant.slot, "system_order": participant.system_order}
        record(
            session,
            actor=actor,
            action="participant.add",
            study_id=participant.study_id,
            participant=participant,
            after=after,
        )
