"""The contact a study's consent page gives: whom participants write to with a
question, or to have their data deleted. An experimenter sets it in the admin pages
(stored with the study, not in an edited template); until it is set the study's links
do not open (:func:`study.participants.participant_state.awaiting_contact`).

A contact is the study's own, not the server's: the consent page is the study's
ethics document, and each study has the researcher responsible for it and its own
approval's reference; one installation runs several studies (the user study, a
student's ablation). A server-wide contact would put a name nobody chose for this
study on its consent page, the placeholder's fault again.
"""

from __future__ import annotations

from sqlmodel import Session

from study.accounts.audit import record
from study.free_text import check_free_text
from study.participants.actions import ActionError, Actor, iso
from study.storage.tables import CONTACT_MAX, Study
from study.storage.transaction import committed, lock_study

CONTACT_EXAMPLE = "Dr A. Person, a.person@lab.example, ethics approval Pro00000000"
"""What a contact looks like (the form's placeholder)."""


def checked_contact(text: object) -> str:
    """``text`` trimmed, if it can be a consent page's contact: 1 to ``CONTACT_MAX``
    characters on one line, no control or bidirectional formatting character
    (:mod:`study.free_text`); else :class:`ActionError` saying what is taken."""
    trimmed = text.strip() if isinstance(text, str) else ""
    if not 1 <= len(trimmed) <= CONTACT_MAX:
        raise ActionError(
            f"contact: 1 to {CONTACT_MAX} characters (a name and an e-mail address, say), got {len(trimmed)}"
        )
    check_free_text("contact", trimmed)
    line_break = next((character for character in trimmed if character in "\t\n\r"), None)
    if line_break is not None:
        raise ActionError(
            f"contact: one line, got U+{ord(line_break):04X} (a tab or a line break): "
            "the consent page says it in a sentence"
        )
    return trimmed


def set_contact(session: Session, study: Study, text: object, *, actor: Actor) -> Study:
    """Set the contact ``study``'s consent page gives (:func:`checked_contact`), which
    opens its links. It may change later (a researcher leaves): participants who
    consent from then on see the new one, and the audit log says when each was set.
    Audited as ``study.contact`` with the contact before and after; the same contact
    again stores nothing. Refused for a closed study."""
    contact = checked_contact(text)
    with committed(session):
        lock_study(session, study)
        if study.closed_at is not None:
            raise ActionError(
                f"study {study.id} has been closed since {iso(study.closed_at)}: its contact stays"
            )
        if contact == study.contact:
            return study
        before = study.contact
        study.contact = contact
        session.add(study)
        record(
            session,
            actor=actor,
            action="study.contact",
            study_id=study.id,
            before={"contact": before},
            after={"contact": contact},
        )
    return study
