"""A participant's keys and buttons for mode, open and close, as the pages name them."""

import re

from server.webapp.control_keys import DEFAULT_KEYS, PRESET_BUTTONS, control_keys
from web import STATIC_DIR

INPUT_JS = (STATIC_DIR / "input.js").read_text()


def test_no_mapping_names_the_default_keys_and_the_presets_buttons():
    assert control_keys(None) == {
        "mode": [{"key": "M"}, {"words": "gamepad button 0"}],
        "open": [{"key": "V"}, {"words": "gamepad button 1"}],
        "close": [{"key": "C"}, {"words": "gamepad button 2"}],
    }


def test_the_defaults_are_input_js_own():
    for control, key in DEFAULT_KEYS.items():
        assert re.search(rf'\n\s+{control}: \[\{{ key: "{key}" \}}\],', INPUT_JS), control
    presets = re.findall(r"buttons: \{ mode: (\d+), open: (\d+), close: (\d+) \}", INPUT_JS)
    assert len(presets) == 2, "both presets"
    assert {tuple(int(b) for b in preset) for preset in presets} == {tuple(PRESET_BUTTONS.values())}


def test_a_learned_mapping_names_its_own_keys_buttons_and_axes():
    mapping = {
        "buttons": {"mode": None, "open": 1, "close": None},
        "inputs": {
            "mode": [{"button": 7}, {"key": "Space"}, {"key": "Digit4"}],
            "open": [{"button": 1}],
            "close": [{"axis": 3, "sign": -1}],
        },
    }
    assert control_keys(mapping) == {
        "mode": [{"key": "Space"}, {"key": "4"}, {"words": "gamepad button 7"}],
        "open": [{"words": "gamepad button 1"}],  # once, though bound twice
        "close": [{"words": "gamepad axis 3 \u2212"}],
    }


def test_a_mapping_without_its_own_inputs_has_the_default_keys_and_an_unbound_control_nothing():
    mapping = {"buttons": {"mode": None, "open": 4, "close": None}}
    assert control_keys(mapping)["open"] == [{"key": "V"}, {"words": "gamepad button 4"}]
    assert control_keys({**mapping, "inputs": {"mode": [], "open": [], "close": []}})["mode"] == []
