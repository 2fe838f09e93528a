"""/joystick in a real browser: the mapping in use on show, one field edited at a
time, a page that fits 1280 px, and a name for every control."""

import pytest

from tests.browser.conftest import COUNT_REWRITES, FAKE_GAMEPAD, STANDARD_GAMEPAD, wait


def _joystick_page(browser, server, *scripts, width=1280):
    context = browser.new_context(viewport={"width": width, "height": 800})
    for script in (FAKE_GAMEPAD, *scripts):
        context.add_init_script(script)
    page = context.new_page()
    page.goto(f"{server}/joystick")
    return page


def _twist(page):
    return float(page.text_content("#out-twist"))


def test_joystick_check_shows_the_mapped_stick_and_saves_the_mapping(browser, server):
    page = _joystick_page(browser, server)
    page.evaluate("window.__pad.axes[1] = -0.8")  # pushed forward
    wait(lambda: float(page.text_content("#out-y")) > 0.5)
    assert "fake flight stick" in page.text_content("#device")
    # Invert y, save: the same push now reads backward, and the mapping survives a reload.
    page.get_by_role("checkbox", name="invert y").check()
    page.click("#mapping button[type=submit]")
    wait(lambda: float(page.text_content("#out-y")) < -0.5)
    page.reload()
    assert page.get_by_role("checkbox", name="invert y").is_checked()
    page.evaluate("window.__pad.axes[1] = -0.8")
    wait(lambda: float(page.text_content("#out-y")) < -0.5)
    # A dead zone: small deflections read 0.
    page.evaluate("window.__pad.axes[1] = -0.05")
    wait(lambda: float(page.text_content("#out-y")) == 0.0)
    page.click("#forget")
    assert not page.get_by_role("checkbox", name="invert y").is_checked()
    page.context.close()


def test_the_readings_are_written_only_when_they_change(browser, server):
    """At every sample the page shows the stick: a reading that has not changed is not
    written again (each write has the browser paint the page anew, 60 times a second)."""
    page = _joystick_page(browser, server, COUNT_REWRITES)
    wait(lambda: "fake flight stick" in page.text_content("#device"))
    page.evaluate("window.__pad.axes[0] = 0.5")
    wait(lambda: abs(float(page.text_content("#out-x"))) > 0.2)
    page.wait_for_timeout(1000)  # some 60 samples, all alike
    assert page.evaluate("window.__writes") >= 2, "the device and the push were written"
    assert page.evaluate("window.__rewrites") == []
    page.close()


def test_a_standard_gamepad_twists_with_the_right_stick_or_the_bumpers(browser, server):
    page = _joystick_page(browser, server, STANDARD_GAMEPAD)
    page.evaluate("window.__pad.axes[2] = 0.8")  # right stick to the right: clockwise
    wait(lambda: _twist(page) < -0.5)
    page.evaluate("window.__pad.axes[2] = 0")
    page.evaluate("window.__pad.pressed[4] = true")  # left bumper: counter-clockwise, full rate
    wait(lambda: _twist(page) == 1.0)
    page.evaluate("window.__pad.pressed[4] = false; window.__pad.pressed[5] = true")
    wait(lambda: _twist(page) == -1.0)
    assert page.text_content("#out-buttons") == "-", "the bumpers are not also mode or gripper buttons"
    page.context.close()


def test_a_standard_gamepad_shows_the_standard_preset_and_one_edit_keeps_the_rest(browser, server):
    page = _joystick_page(browser, server, STANDARD_GAMEPAD)
    preset = page.get_by_role("combobox", name="Preset")
    wait(lambda: preset.input_value() == "standard")
    assert page.get_by_role("spinbutton", name="counter-clockwise twist button").input_value() == "4"
    assert page.get_by_role("spinbutton", name="clockwise twist button", exact=True).input_value() == "5"
    assert page.get_by_role("spinbutton", name="Dead zone").input_value() == "0.15"
    # One field edited: the bumpers still twist (the rest stays the standard preset).
    page.get_by_role("spinbutton", name="Dead zone").fill("0.2")
    page.evaluate("window.__pad.pressed[4] = true")
    wait(lambda: _twist(page) == 1.0)
    assert preset.input_value() == "standard"
    page.context.close()


def test_the_page_fits_1280_px_without_scrolling_sideways(browser, server):
    page = _joystick_page(browser, server, width=1280)
    overflow = page.evaluate("document.documentElement.scrollWidth - document.documentElement.clientWidth")
    assert overflow <= 0
    page.context.close()


@pytest.mark.parametrize("axis", ["x", "y", "twist"])
def test_every_control_has_its_own_name(browser, server, axis):
    page = _joystick_page(browser, server)
    assert page.get_by_role("spinbutton", name=f"{axis} axis", exact=True).count() == 1
    assert page.get_by_role("checkbox", name=f"invert {axis}", exact=True).count() == 1
    assert page.get_by_role("spinbutton", name="clockwise twist button", exact=True).count() == 1
    page.context.close()


def test_a_saved_mapping_that_cannot_be_used_is_ignored(browser, server):
    broken = "localStorage.setItem('pointandgo.mapping', JSON.stringify({axes: {}, buttons: {}}))"
    page = _joystick_page(browser, server, broken)
    page.evaluate("window.__pad.axes[1] = -0.8")  # pushed forward: the preset reads it
    wait(lambda: float(page.text_content("#out-y")) > 0.5)
    page.context.close()


def test_a_mapping_typed_wrong_is_neither_used_nor_saved(browser, server):
    page = _joystick_page(browser, server)
    page.get_by_role("spinbutton", name="Dead zone").fill("5")
    wait(lambda: "dead zone" in page.text_content("#problems"))
    page.evaluate("window.__pad.axes[1] = -0.8")  # the preset's dead zone (0.1) still in use
    wait(lambda: float(page.text_content("#out-y")) > 0.5)
    page.click("#mapping button[type=submit]")
    assert page.text_content("#saved").startswith("Not saved")
    assert page.evaluate("localStorage.getItem('pointandgo.mapping')") is None
    page.context.close()


@pytest.mark.parametrize("reading", ["-7", "1.5"])  # NaN and Infinity read 0 already
def test_a_broken_axis_reading_moves_nothing(browser, server, reading):
    page = _joystick_page(browser, server)
    page.evaluate("window.__pad.axes[1] = -0.8")
    wait(lambda: float(page.text_content("#out-y")) > 0.5)
    page.evaluate(f"window.__pad.axes[1] = {reading}")  # outside the Gamepad API's [-1, 1]
    wait(lambda: float(page.text_content("#out-y")) == 0.0)
    page.context.close()
