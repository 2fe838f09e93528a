"""A participant's own keys and buttons for mode, open and close, as the pages name them.

The joystick check stores the participant's mapping (``Participant.mapping``, in
the shape of web/static/input.js; None: the page's preset for the gamepad it sees,
with the default keys). The pages before a trial name what the participant
presses, not "the mode button": each control's keys (as ``<kbd>``), then its
gamepad button and any gamepad button or axis bound to it, as the live page's
keys table and the joystick check write them (input.js ``describeBinding``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

BUTTON_CONTROLS = ("mode", "open", "close")
DEFAULT_KEYS = {"mode": "KeyM", "open": "KeyV", "close": "KeyC"}
"""input.js DEFAULT_INPUTS for the buttons: the keys of a mapping that names none (a test
checks they agree)."""
PRESET_BUTTONS = {"mode": 0, "open": 1, "close": 2}
"""The gamepad buttons of both of input.js's presets (a test checks they agree)."""
KEY_PREFIX = re.compile(r"^(Key|Digit)")
"""KeyboardEvent.code "KeyM" is the key M, "Digit1" the key 1 (input.js describeBinding)."""
MINUS = "\u2212"
"""The minus sign of an axis bound the negative way, as input.js writes it."""


def control_keys(mapping: Mapping[str, Any] | None) -> dict[str, list[dict[str, str]]]:
    """For each of mode, open and close, what presses it in ``mapping``: a list of
    ``{"key": "M"}`` (a key, for ``<kbd>``) and ``{"words": "gamepad button 0"}``, keys
    first; empty when nothing does. A mapping without its buttons is one the page cannot
    use (input.js ``mappingProblems``): the page drives by its preset then, and so it is named."""
    if mapping is not None and not isinstance(mapping.get("buttons"), Mapping):
        mapping = None
    return {control: _inputs_of(mapping, control) for control in BUTTON_CONTROLS}


def _inputs_of(mapping: Mapping[str, Any] | None, control: str) -> list[dict[str, str]]:
    if mapping is None:
        bindings: list[Mapping[str, Any]] = [{"key": DEFAULT_KEYS[control]}]
        button = PRESET_BUTTONS[control]
    else:
        inputs = mapping.get("inputs")
        bindings = inputs[control] if inputs is not None else [{"key": DEFAULT_KEYS[control]}]
        button = mapping["buttons"][control]
    keys = [{"key": KEY_PREFIX.sub("", binding["key"])} for binding in bindings if "key" in binding]
    others = [{"words": _words(binding)} for binding in bindings if "key" not in binding]
    if button is not None and {"button": button} not in bindings:
        others.insert(0, {"words": f"gamepad button {button}"})
    return keys + others


def _words(binding: Mapping[str, Any]) -> str:
    if "button" in binding:
        return f"gamepad button {binding['button']}"
    return f"gamepad axis {binding['axis']} {'+' if binding['sign'] > 0 else MINUS}"
