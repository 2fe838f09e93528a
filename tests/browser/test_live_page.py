"""The live page in a real browser: Debian's headless Chromium, driven by Playwright.

A fake gamepad (navigator.getGamepads overridden by an init script, which
applies inside the viewer's frame too) pushes forward, presses a button; the
keyboard fallback moves the arm. Effects and counts are asserted, not rates:
the 3D view is drawn in software (SwiftShader) on a shared two-core machine, so
rates are printed and recorded, never asserted.
"""

import time

import numpy as np
import pytest

from tests.browser.conftest import (
    FAKE_GAMEPAD,
    SOFTWARE_COMPOSITING,
    chromium,
    create_session,
    state,
    wait,
)


def _start_from_the_sandbox(page, server, sessions, scene, system):
    page.goto(server)
    page.check(f"input[value={scene}]")
    page.check(f"input[value={system}]")
    page.click("button[type=submit]")
    page.wait_for_url("**/live/*")
    token = page.url.rstrip("/").split("/")[-1]
    sessions.append(token)
    wait(lambda: page.text_content("#hud-connection") == "connected")
    return token


def _open_live(page, server, sessions, scene):
    """A new session of ``scene`` (ended after the test), its live page open and
    connected; the session's token."""
    token = create_session(server, scene)
    sessions.append(token)
    _connect(page, server, token)
    return token


def _connect(page, server, token):
    page.goto(f"{server}/live/{token}")
    wait(lambda: page.text_content("#hud-connection") == "connected")


def _moved(server, token, start, metres):
    """The first state whose pinch point is more than ``metres`` from ``start``'s."""
    return wait(
        lambda: (
            (s := state(server, token))
            and np.linalg.norm(np.subtract(s["pinch_pos"], start["pinch_pos"])) > metres
            and s
        )
    )


@pytest.mark.pictures
def test_sandbox_lists_every_scene_and_system(browser, server, picture):
    page = browser.new_page(viewport={"width": 1100, "height": 700})
    page.goto(server)
    scenes = page.locator("input[name=scene]").evaluate_all("els => els.map(e => e.value)")
    systems = page.locator("input[name=system]").evaluate_all("els => els.map(e => e.value)")
    assert scenes == ["banana", "cereal", "cabinet", "rotation", "translation", "practice"]
    assert systems == ["cartesian", "png", "png-vel", "scl"]
    page.screenshot(path=picture("sandbox.png"))
    page.close()


@pytest.mark.pictures
def test_gamepad_and_keyboard_drive_the_arm(browser, server, sessions, picture):
    context = browser.new_context(viewport={"width": 1280, "height": 760})
    context.add_init_script(FAKE_GAMEPAD)
    page = context.new_page()
    token = _start_from_the_sandbox(page, server, sessions, "rotation", "png")
    start = state(server, token)

    # Forward on the stick: the browser's y axis is + toward the user, so -1 is forward.
    page.evaluate("window.__pad.axes[1] = -1")
    moved = _moved(server, token, start, 0.05)
    page.evaluate("window.__pad.axes[1] = 0")
    step = np.subtract(moved["pinch_pos"], start["pinch_pos"])
    along = step @ np.array(start["z3"])
    assert along > 0.9 * np.linalg.norm(step), "the pinch point went along z3"
    assert abs(step[2]) < 0.005

    # A press of button 0 switches the mode once.
    page.evaluate("window.__pad.pressed[0] = true")
    wait(lambda: state(server, token)["mode_switches"] >= 1)
    page.evaluate("window.__pad.pressed[0] = false")
    time.sleep(0.5)
    assert state(server, token)["mode_switches"] == 1
    wait(lambda: page.text_content("#hud-mode") == "rotation")

    # Back to translation, then the keyboard: hold K (back; the stick's push may
    # have taken the gripper up to the board, as the slow page lets it run on).
    page.evaluate("window.__pad.pressed[0] = true")
    wait(lambda: state(server, token)["mode_switches"] == 2)
    page.evaluate("window.__pad.pressed[0] = false")
    before = state(server, token)
    page.locator("#hud h1").click()  # focus on the page, away from the buttons
    page.keyboard.down("KeyK")
    back = _moved(server, token, before, 0.03)
    page.keyboard.up("KeyK")
    assert np.subtract(back["pinch_pos"], before["pinch_pos"]) @ np.array(before["z3"]) < -0.025
    page.screenshot(path=picture("live.png"))
    context.close()


def _tap(page, code):
    """A key that goes down and up within one task of the page: no sample falls
    between the two, as when a starved page samples rarely."""
    page.evaluate(
        """(code) => {
          window.dispatchEvent(new KeyboardEvent("keydown", {code}));
          window.dispatchEvent(new KeyboardEvent("keyup", {code}));
        }""",
        code,
    )


def test_a_press_released_before_the_next_sample_counts_once(browser, server, sessions):
    page = browser.new_page()
    token = _open_live(page, server, sessions, "translation")
    for presses in (1, 2, 3):
        _tap(page, "KeyM")
        wait(lambda: state(server, token)["mode_switches"] >= presses)  # noqa: B023
        time.sleep(0.3)  # a latched press is sent once, not again with the next samples
        assert state(server, token)["mode_switches"] == presses
    page.close()


@pytest.mark.parametrize("compositing", ["gpu", "software"])
def test_with_the_real_view_every_press_arrives(playwright, server, sessions, record_property, compositing):
    """The issue's presses (400 ms and 60 ms) and a 2 s push, on a page whose 3D view
    is drawn by SwiftShader, composited on the (software) GPU as a browser with a GPU
    does, or in software (the worst case: see conftest.CHROMIUM_ARGS). The presses
    all count; the send rate and the distance are printed (-s) and recorded, not
    asserted (the machine's load sets them)."""
    extra_args = SOFTWARE_COMPOSITING if compositing == "software" else []
    with chromium(playwright, *extra_args) as browser:
        page = browser.new_page(viewport={"width": 1280, "height": 760})
        token = _open_live(page, server, sessions, "banana")  # free space ahead: 200 mm in 2 s
        wait(lambda: state(server, token)["client"] is not None)  # the page reports its rate
        page.locator("#hud h1").click()
        for hold_ms in (400, 60, 400, 60):
            page.keyboard.press("KeyM", delay=hold_ms)
            time.sleep(0.3)
        wait(lambda: state(server, token)["mode_switches"] >= 4)
        time.sleep(1.0)
        assert state(server, token)["mode_switches"] == 4, "each press once"

        before = state(server, token)  # an even number of switches: translation again
        page.keyboard.down("KeyI")
        time.sleep(2.0)
        page.keyboard.up("KeyI")
        time.sleep(1.0)
        after = state(server, token)
    moved_mm = 1000 * float(np.linalg.norm(np.subtract(after["pinch_pos"], before["pinch_pos"])))
    client = after["client"]
    record_property("send_hz", client["send_hz"])
    record_property("push_2s_mm", moved_mm)
    print(
        f"{compositing} compositing: page send rate {client['send_hz']} Hz, view reduced "
        f"{client['view_reduced']}, slow {client['slow_s']} s; a 2 s push moved {moved_mm:.0f} mm "
        "(the cap: 200 mm)"
    )
    assert moved_mm > 0.0


BUSY = "setInterval(() => { const end = performance.now() + 80; while (performance.now() < end); }, 100)"


def test_a_starved_page_says_so_and_lowers_what_its_view_costs(browser, server, sessions):
    page = browser.new_page()
    token = _open_live(page, server, sessions, "translation")
    # Keep the page's thread busy 80 ms in every 100 (as a slow 3D view does): it
    # cannot sample 30 times a second.
    page.evaluate(BUSY)
    wait(lambda: page.is_visible("#hud-notice"))  # first its frames are capped ...
    assert "too slow" in page.text_content("#hud-notice")
    assert page.evaluate("document.getElementById('view').contentWindow.pointandgoFrameCap.maxFps") == 20
    wait(lambda: "fixedDpr=" in page.get_attribute("#view", "src"))  # ... then viser's pixel ratio
    client = wait(lambda: (c := state(server, token)["client"]) and c["view_reduced"] and c)
    assert client["send_hz"] < 30
    assert client["slow_s"] > 1.0
    page.close()


def test_the_hud_shows_the_trial_the_gripper_and_the_robot(browser, server, sessions):
    token = create_session(server, "rotation")
    sessions.append(token)
    page = browser.new_page()
    served = page.request.get(f"{server}/live/{token}").text()
    assert state(server, token)["instruction"] in served, "in the page as served, before any script"
    _connect(page, server, token)
    # Which circle to aim at: the trial's own instruction (it changes at each reset).
    wait(lambda: page.text_content("#instruction") == state(server, token)["instruction"])
    assert "circle" in page.text_content("#instruction")
    assert page.text_content("#hud-progress").startswith("laser dot")
    assert "% of real time" in page.text_content("#hud-speed")
    assert page.text_content("#hud-gripper") == "closed", "the trial starts with the laser in hand"
    page.locator("#hud h1").click()
    page.keyboard.press("KeyV")
    wait(lambda: page.text_content("#hud-gripper") == "open")
    # A mode change is announced in the HUD's live region, and so is a new trial's target.
    region = page.locator("#hud [aria-live=polite]")
    page.keyboard.press("KeyM")
    wait(lambda: region.text_content() == "Mode: rotation.")
    first = state(server, token)["instruction"]
    for _ in range(12):  # each reset draws the target anew: one soon names another circle
        page.click("#reset")
        time.sleep(0.5)
        if (instruction := state(server, token)["instruction"]) != first:
            break
    assert instruction != first
    wait(lambda: region.text_content() == f"New trial. {instruction}")
    assert page.text_content("#instruction") == instruction
    # The page stops sending: the server says input is stale, and the HUD says so.
    page.evaluate("window.pointandgoInput.onSample = () => {}")
    wait(lambda: page.text_content("#hud-robot").startswith("stopped"))
    page.close()


def test_the_live_page_says_when_its_session_has_ended(browser, server, sessions):
    page = browser.new_page()
    token = _open_live(page, server, sessions, "translation")
    page.request.delete(f"{server}/api/sessions/{token}")  # the experimenter ends it
    wait(lambda: page.text_content("#hud-connection") == "ended")
    assert page.text_content("#hud-notice") == "This session was closed."  # the server's words
    time.sleep(1.5)
    assert page.text_content("#hud-connection") == "ended", "and does not try to reconnect"
    page.close()


def test_a_page_replaced_by_another_says_so_and_stays_away(browser, server, sessions):
    token = create_session(server, "translation")
    sessions.append(token)
    first, second = browser.new_page(), browser.new_page()
    _connect(first, server, token)
    second.goto(f"{server}/live/{token}")  # it sends input: it drives now
    wait(lambda: first.text_content("#hud-connection") == "ended")
    assert first.text_content("#hud-notice") == "This session is now driven from another page."
    time.sleep(1.5)  # had the first page reconnected, it would have taken over again
    assert second.text_content("#hud-connection") == "connected"
    assert first.text_content("#hud-connection") == "ended"
    first.close()
    second.close()


def test_every_reset_is_announced_as_a_new_trial(browser, server, sessions):
    """A task without a target keeps its instruction: the trial's number tells."""
    page = browser.new_page()
    token = _open_live(page, server, sessions, "banana")
    region = page.locator("#hud [aria-live=polite]")
    for trial in (2, 3):
        page.click("#reset")
        wait(lambda: state(server, token)["trial"] == trial)  # noqa: B023
        wait(lambda: region.text_content().startswith("New trial."))
        page.evaluate("document.querySelector('#hud [aria-live=polite]').textContent = ''")
    page.close()


def test_scls_page_shows_only_the_keys_that_do_something(browser, server, sessions):
    """SCL has no modes and maps the two tilts only: its keys table has the tilts and
    the gripper, no mode key and no twist, and the HUD no mode rows; Point and Go's
    has them all. The tilt keys move the arm."""
    page = browser.new_page()
    rows = {}
    for system in ("scl", "png"):
        _start_from_the_sandbox(page, server, sessions, "banana", system)
        rows[system] = page.locator("#keys tr").evaluate_all("rows => rows.map(r => r.cells[1].textContent)")
        hidden = page.locator("#hud-mode").evaluate("e => e.hidden")
        assert hidden == (system == "scl")
    assert "tilt forward (y)" in rows["scl"]
    assert "close the gripper" in rows["scl"]
    assert not [words for words in rows["scl"] if "twist" in words or "mode" in words]
    assert {"switch mode", "twist left", "twist right"} <= set(rows["png"])
    page.close()
    page = browser.new_page()
    token = _start_from_the_sandbox(page, server, sessions, "banana", "scl")
    start = state(server, token)
    page.locator("#hud h1").click()
    page.keyboard.down("KeyI")
    moved = _moved(server, token, start, 0.01)
    page.keyboard.up("KeyI")
    assert moved["mode_switches"] == 0
    page.close()
