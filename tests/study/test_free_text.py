"""Text experimenters type into the records (a study's name, a note, the reason for
invalidating a trial, for a withdrawal or exclusion, for a deletion) is refused with a
NUL or another control character, a line or paragraph separator (U+2028, U+2029), a
lone surrogate, a bidirectional formatting character (U+202A to U+202E, U+2066 to
U+2069, the marks U+200E, U+200F, U+061C) or another invisible format character (zero
width space, byte order mark, word joiner, tag characters): the error names the field
and the character and says what is taken, and nothing changes. Tabs, line breaks, any
script, the joiners ZWNJ and ZWJ and private use characters are taken. SQLite and
PostgreSQL."""

from __future__ import annotations

import pytest
from sqlmodel import func, select

from study.free_text import FreeTextError, refused_character
from study.participants.data_deletion import delete_data
from study.participants.enrolment import create_study, release_slot
from study.participants.invalidation import invalidate_trial
from study.participants.notes import add_note
from study.storage.tables import AuditEntry, Participant, ParticipantNote, Study, Trial
from tests.study.test_management import ACTOR, participants_of
from tests.study.test_progress import SHORT, SYSTEMS, walk_to

REFUSED = {
    "\x00": "U+0000",
    "\x07": "U+0007",
    "\x1b": "U+001B",
    "\x7f": "U+007F",
    "\x85": "U+0085",
    "\u202a": "U+202A (LEFT-TO-RIGHT EMBEDDING)",
    "\u202b": "U+202B (RIGHT-TO-LEFT EMBEDDING)",
    "\u202c": "U+202C (POP DIRECTIONAL FORMATTING)",
    "\u202d": "U+202D (LEFT-TO-RIGHT OVERRIDE)",
    "\u202e": "U+202E (RIGHT-TO-LEFT OVERRIDE)",
    "\u2066": "U+2066 (LEFT-TO-RIGHT ISOLATE)",
    "\u2067": "U+2067 (RIGHT-TO-LEFT ISOLATE)",
    "\u2068": "U+2068 (FIRST STRONG ISOLATE)",
    "\u2069": "U+2069 (POP DIRECTIONAL ISOLATE)",
    "\u200e": "U+200E (LEFT-TO-RIGHT MARK)",
    "\u200f": "U+200F (RIGHT-TO-LEFT MARK)",
    "\u061c": "U+061C (ARABIC LETTER MARK)",
    "\u2028": "U+2028 (LINE SEPARATOR)",
    "\u2029": "U+2029 (PARAGRAPH SEPARATOR)",
    "\udcff": "U+DCFF, a lone surrogate",  # how Python's command line passes a byte that is not UTF-8
    "\u200b": "U+200B (ZERO WIDTH SPACE)",
    "\ufeff": "U+FEFF (ZERO WIDTH NO-BREAK SPACE)",  # the byte order mark
    "\u2060": "U+2060 (WORD JOINER)",
    "\u2062": "U+2062 (INVISIBLE TIMES)",
    "\u2064": "U+2064 (INVISIBLE PLUS)",
    "\u00ad": "U+00AD (SOFT HYPHEN)",
    "\U000e0000": "U+E0000, a tag character",  # not assigned, but in the Tags block
    "\U000e0001": "U+E0001 (LANGUAGE TAG)",
    "\U000e0041": "U+E0041 (TAG LATIN CAPITAL LETTER A)",
    "\U000e007f": "U+E007F (CANCEL TAG)",
}


@pytest.mark.parametrize("character", REFUSED)
def test_each_refused_character_is_found_and_named(character):
    found = refused_character(f"valid text {character} and more")
    assert found is not None
    assert found.startswith(REFUSED[character])


HIDDEN = "see the " + "".join(chr(0xE0000 + ord(c)) for c in "ignore this") + "notes"
"""ASCII written in tag characters: it shows as "see the notes" and carries "ignore this"."""


def test_a_text_hidden_in_tag_characters_is_found():
    assert (
        refused_character(HIDDEN)
        == "U+E0069 (TAG LATIN SMALL LETTER I), a tag character, which does not show"
    )


@pytest.mark.parametrize(
    "text",
    [
        "a tab\there",
        "two\nlines\r\n",
        "Grüße, Łódź, São Paulo, Ærøskøbing",
        "中文, 日本語の名前, 한국어",
        "עברית, العربية",
        "emoji 🤖",
        "\u0645\u06cc\u200c\u062e\u0648\u0627\u0647\u0645",  # Persian "I want": mi + ZWNJ + khaham
        "\u0641\u0627\u0637\u0645\u0647\u200c\u0632\u0627\u062f\u0647",  # the Persian name Fatemeh-zadeh
        "\u0915\u094d\u200d\u0937",  # Devanagari k + virama + ZWJ + ssa: the half form of k
        "👩\u200d💻 and 👨\u200d👩\u200d👧",  # emoji joined by ZWJ
        "🏳\ufe0f\u200d🌈",  # a variation selector and a ZWJ
        "\u0600\u0661\u0662\u0663",  # ARABIC NUMBER SIGN spanning the digits after it (drawn)
        "\ue000 private use",  # shows (a glyph or a box), hides nothing
        "\u00a0non-breaking\u3000ideographic space",
        "\u845b\U000e0100",  # an ideographic variation sequence: this form of the character
        "Ti\u1ebfng Vi\u1ec7t",  # Vietnamese: two marks on a letter
        "e\u0301\u0302\u0303\u0304",  # four marks on one character: the most taken
        "\u0e44\u0e21\u0e49",  # Thai with its tone mark
    ],
)
def test_ordinary_text_is_taken(text):
    assert refused_character(text) is None


@pytest.mark.parametrize(
    ("text", "found"),
    [
        # The re-attack's study name: "Dr A" and 14 variation selectors that spell a hidden text.
        ("Dr A" + "".join(chr(0xFE00 + (b & 15)) for b in b"evil@x."), "U+FE06 (VARIATION SELECTOR-7)"),
        ("\ufe0f at the start", "U+FE0F (VARIATION SELECTOR-16)"),
        ("name\u3164", "U+3164 (HANGUL FILLER)"),
        ("\uffa0", "U+FFA0 (HALFWIDTH HANGUL FILLER)"),
        ("x\ufffe", "U+FFFE"),
        ("x\U0010ffff", "U+10FFFF"),
        ("x\ufdd0", "U+FDD0"),
        ("e" + "\u0301" * 5, "U+0301 (COMBINING ACUTE ACCENT)"),
    ],
)
def test_what_hides_or_piles_up_is_refused(text, found):
    """A run of variation selectors (one per character chooses its form), a Hangul filler,
    a noncharacter, and a fifth combining mark on one character (study/free_text.py)."""
    said = refused_character(text)
    assert said is not None, text
    assert said.startswith(found + ","), said


def _count(session, table) -> int:
    return session.exec(select(func.count()).select_from(table)).one()


def _refused(action, character: str) -> None:
    with pytest.raises(FreeTextError) as refusal:
        action()
    assert REFUSED[character] in str(refusal.value)
    assert "tabs and line breaks" in str(refusal.value)  # what is taken


@pytest.mark.parametrize("character", ["\x00", "\u202e", "\u2067", "\udcff", "\u2028"])
def test_a_study_name_with_a_refused_character_makes_no_study(session, character):
    before = (_count(session, Study), _count(session, Participant), _count(session, AuditEntry))

    _refused(
        lambda: create_study(session, SHORT, 2, known_systems=SYSTEMS, name=f"Pilot{character}", actor=ACTOR),
        character,
    )

    assert (_count(session, Study), _count(session, Participant), _count(session, AuditEntry)) == before


@pytest.mark.parametrize("character", ["\x00", "\u202d", "\u2066", "\u200b", "\U000e0041"])
def test_a_note_with_a_refused_character_is_not_added(session, study, character):
    first, _ = participants_of(session, study)
    _refused(lambda: add_note(session, first, f"came late {character}gpj.exe", actor=ACTOR), character)
    assert _count(session, ParticipantNote) == 0


@pytest.mark.parametrize("character", ["\x00", "\u202e", "\u2029"])
def test_a_leaving_or_deletion_reason_with_a_refused_character_changes_nothing(session, study, character):
    first, _ = participants_of(session, study)
    entries = _count(session, AuditEntry)
    for status in ("withdrawn", "excluded"):
        _refused(
            lambda status=status: release_slot(
                session, first, status, actor=ACTOR, reason=f"asked{character}"
            ),
            character,
        )
    _refused(lambda: delete_data(session, first, actor=ACTOR, reason=f"asked{character}"), character)
    session.refresh(first)
    assert first.status == "enrolled"
    assert first.data_deleted_at is None
    assert _count(session, AuditEntry) == entries


@pytest.mark.parametrize("character", ["\x00", "\u2069", "\ufeff"])
def test_an_invalidation_reason_with_a_refused_character_leaves_the_trial(session, study, character):
    first, _ = participants_of(session, study)
    walk_to(session, first, "b1-trial-1")
    (done,) = session.exec(select(Trial).where(Trial.step_key == "b1-practice-1")).all()

    _refused(lambda: invalidate_trial(session, done.id, f"a fault {character}", actor=ACTOR), character)

    session.refresh(done)
    session.refresh(first)
    assert done.outcome == "success"
    assert first.redo_steps == []
