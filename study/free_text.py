"""What experimenters type into the study's records (a study's name, notes, the reasons
for invalidating a trial, for a withdrawal, an exclusion or a deletion, the consent
page's contact): text of any script, with tabs and line breaks (``\\n``, ``\\r``), but
none of these:

- a control character: a NUL cuts the text short in C code and PostgreSQL refuses it;
  the others do not show;
- a line or paragraph separator (U+2028, U+2029, categories Zl and Zp): a line break
  to some readers (a browser, ``str.splitlines``) and none to others (a CSV reader,
  ``grep``), so that one line would not be one line everywhere;
- a lone surrogate (U+D800-U+DFFF, category Cs): no character at all; UTF-8 cannot
  encode it, so neither database can store it (a command line's undecodable bytes
  arrive as one);
- an invisible format character (category Cf): the bidirectional ones (U+202A-U+202E,
  U+2066-U+2069, the marks U+200E, U+200F, U+061C) reorder what is shown after them,
  so that the audit log or an export could read otherwise than it was written (the
  "Trojan Source" of CVE-2021-42574); the others (the zero width space U+200B, the
  byte order mark U+FEFF, the word joiner and invisible operators U+2060-U+2064, the
  soft hyphen U+00AD, the tag characters U+E0000-U+E007F, which can spell a hidden
  text) show nothing, so that two texts that look the same differ, or a text carries
  what nobody reading it sees. Taken all the same are the joiners ZWNJ and ZWJ
  (U+200C, U+200D), which Persian, the Indic scripts and emoji sequences need, and the
  format characters scripts write with (:data:`SCRIPT_FORMAT`).

- a noncharacter (U+FDD0-U+FDEF, U+FFFE, U+FFFF and their like in every plane): no
  character any font draws;
- a Hangul filler standing alone (U+3164, U+FFA0): a letter that shows nothing, the
  usual "invisible name";
- a run of variation selectors (U+FE00-U+FE0F, U+E0100-U+E01EF, U+180B-U+180F): one
  after a character chooses its form (VS16 makes ❤️ an emoji), but a run of them shows
  nothing and can spell a hidden text, byte by byte, as the tag characters can;
- more than :data:`MAX_MARKS` combining marks on one character: no script stacks more,
  and a pile of them draws over the lines around it.

Private use characters (U+E000-U+F8FF and planes 15-16) are taken: they show (as the
font's glyph, or a box), so they hide nothing, and some CJK texts still use them for
rare characters."""

from __future__ import annotations

import unicodedata

from study.errors import StudyError

ALLOWED_CONTROLS = frozenset("\t\n\r")
BIDI_FORMATTING = frozenset({"LRE", "RLE", "LRO", "RLO", "PDF", "LRI", "RLI", "FSI", "PDI"})
"""Unicode's explicit bidirectional classes (UAX #9): the embeddings, overrides and
isolates, U+202A-U+202E and U+2066-U+2069."""
BIDI_MARKS = frozenset("\u200e\u200f\u061c")
"""LEFT-TO-RIGHT MARK, RIGHT-TO-LEFT MARK, ARABIC LETTER MARK: invisible, they move text too."""
JOINERS = frozenset("\u200c\u200d")
"""ZERO WIDTH NON-JOINER and ZERO WIDTH JOINER: Persian writes ``می‌خواهم`` with a ZWNJ,
Devanagari and Malayalam choose conjunct forms with them, and emoji sequences (👩‍💻)
are joined by ZWJ."""
SCRIPT_FORMAT = frozenset("\u0600\u0601\u0602\u0603\u0604\u0605\u06dd\u070f\u0890\u0891\u08e2\u180e")
"""Format characters that scripts write with: the Arabic and Syriac signs that span the
digits after them (Unicode's Prepended_Concatenation_Mark, which are drawn), and the
MONGOLIAN VOWEL SEPARATOR of Mongolian words' suffixes."""
TAGS = range(0xE0000, 0xE0080)
"""The Tags block: invisible copies of ASCII (U+E0020-U+E007E) that can carry a text
nobody sees."""
LINE_SEPARATORS = frozenset({"Zl", "Zp"})
HANGUL_FILLERS = frozenset("\u3164\uffa0")
"""HANGUL FILLER and HALFWIDTH HANGUL FILLER: letters (Lo) that draw nothing."""
VARIATION_SELECTORS = (range(0xFE00, 0xFE10), range(0xE0100, 0xE01F0), range(0x180B, 0x1810))
"""The variation selectors, Mongolian's free ones (U+180B-U+180D, U+180F) among them."""
LONE_SELECTOR = "a variation selector with no character of its own to choose a form of (a run hides text)"
COMBINING = frozenset({"Mn", "Me"})
MAX_MARKS = 4
"""Combining marks on one character, at most: Vietnamese stacks two, Tibetan and Thai
three; what is past four is a pile ("Zalgo" text), no script."""

TAKEN = (
    "text of any script, with tabs and line breaks, but no control character, no line or "
    "paragraph separator (U+2028, U+2029), no lone surrogate, no invisible formatting "
    "character (bidirectional controls, zero width space, byte order mark, word joiner, tag "
    "characters; the joiners ZWNJ and ZWJ are taken), no noncharacter, no Hangul "
    f"filler, no run of variation selectors and no more than {MAX_MARKS} combining marks on a character"
)
"""The rule, in words, for the errors."""


class FreeTextError(StudyError, ValueError):
    """Text with a character that is not taken, said with its field and code point."""


def _kind(character: str) -> str | None:
    """What ``character`` is if it is not taken (a few words); None if it is taken."""
    category = unicodedata.category(character)
    if category == "Cc":
        return None if character in ALLOWED_CONTROLS else "a control character"
    if category in LINE_SEPARATORS:
        return "a line or paragraph separator"
    if category == "Cs":
        return "a lone surrogate, which is no character"
    if unicodedata.bidirectional(character) in BIDI_FORMATTING or character in BIDI_MARKS:
        return "a bidirectional formatting character, which reorders the text after it"
    if ord(character) in TAGS:
        return "a tag character, which does not show"
    if category == "Cf" and character not in JOINERS | SCRIPT_FORMAT:
        return "an invisible formatting character"
    if _is_noncharacter(character):
        return "a noncharacter, which no font draws"
    if character in HANGUL_FILLERS:
        return "a Hangul filler, a letter that does not show"
    return None


def _is_noncharacter(character: str) -> bool:
    """U+FDD0-U+FDEF and the last two code points of each plane (U+FFFE, U+FFFF, …): set
    aside for good, whatever Python's Unicode version (unassigned code points are not
    refused: one this Python does not know may be a new emoji)."""
    code = ord(character)
    return 0xFDD0 <= code <= 0xFDEF or code & 0xFFFE == 0xFFFE


def _is_variation_selector(character: str) -> bool:
    return any(ord(character) in block for block in VARIATION_SELECTORS)


def refused_character(text: str) -> str | None:
    """The first character of ``text`` that is not taken, as ``U+XXXX (NAME), what it
    is``; None if there is none."""
    previous = ""
    marks = 0  # combining marks in a row just before
    for character in text:
        kind = _kind(character)
        if (
            kind is None
            and _is_variation_selector(character)
            and (not previous or _is_variation_selector(previous))
        ):
            kind = LONE_SELECTOR
        marks = marks + 1 if unicodedata.category(character) in COMBINING else 0
        if kind is None and marks > MAX_MARKS:
            kind = f"a combining mark past the {MAX_MARKS} that one character may carry"
        if kind is not None:
            name = unicodedata.name(character, "")
            return f"U+{ord(character):04X}{f' ({name})' if name else ''}, {kind}"
        previous = character
    return None


def check_free_text(field: str, text: str | None) -> None:
    """Refuse ``text`` (:class:`FreeTextError`, naming the character and saying what is
    taken) if it has a character :data:`TAKEN` does not allow."""
    if text is None:
        return
    found = refused_character(text)
    if found is not None:
        raise FreeTextError(f"{field}: has {found}; taken: {TAKEN}")
