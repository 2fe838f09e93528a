"""The live page's input and words in Debian's headless Chromium, with its 3D views left
out (each view's page is answered with an empty one, or a stand-in that draws a canvas):
what these tests check, the sandbox's choices, a fake gamepad's push and press and the
keyboard's, the presses the server counts, the page's notices and the HUD's and the
keys' rows, is the page's own and the input socket's, so they need no view drawn in
software, and run beside the other tests (test_live_page.py's tests draw the view, one
at a time). With --pictures (dev.py pictures) the drive has the real views, for the
README's picture of the live page."""

import numpy as np
import pytest

from tests.browser.conftest import (
    COUNT_REWRITES,
    FAKE_GAMEPAD,
    VIEW_PAGES,
    VIEW_STEP_KEY,
    create_session,
    remembered_view_step,
    stand_in_views,
    state,
    wait,
    wait_for_handlers,
)
from tests.browser.test_live_page import (
    COUNT_SOCKETS,
    KEY_CLOSE,
    PAD_CLOSE,
    _after_the_reconnect_delay,
    _connect,
    _hold_until_taken,
    _moved,
    _open_live,
    _start_from_the_sandbox,
    _tap,
)


def _viewless_page(browser):
    """A new page whose 3D views are empty pages (a sandbox page sends input from the
    start; only a study's waits for its view to draw)."""
    page = browser.new_page()
    page.route(VIEW_PAGES, lambda route: route.fulfill(body="<!doctype html><title>no view</title>"))
    return page


@pytest.mark.pictures
def test_sandbox_lists_every_scene_and_system(browser, server, picture):
    page = browser.new_page(viewport={"width": 1100, "height": 700})
    page.goto(server)
    scenes = page.locator("input[name=scene]").evaluate_all("els => els.map(e => e.value)")
    systems = page.locator("input[name=system]").evaluate_all("els => els.map(e => e.value)")
    assert scenes == ["banana", "cereal", "cabinet", "rotation", "translation", "practice"]
    assert systems == ["cartesian", "png", "png-vel", "scl"]
    picture(page, "sandbox.png")
    page.close()


@pytest.mark.pictures
def test_gamepad_and_keyboard_drive_the_arm(request, browser, server, sessions, picture):
    context = browser.new_context(viewport={"width": 1280, "height": 760})
    context.add_init_script(FAKE_GAMEPAD)
    if not request.config.getoption("--pictures"):  # the README's picture has the real view
        stand_in_views(context)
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
    assert _hold_until_taken(page, server, token, *PAD_CLOSE)["mode_switches"] == 1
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
    picture(page, "live.png")
    context.close()


def test_a_press_between_two_samples_counts_once(browser, server, sessions):
    page = _viewless_page(browser)
    token = _open_live(page, server, sessions, "translation")
    for presses in (1, 2, 3):
        _tap(page, "KeyM")
        wait(lambda: state(server, token)["mode_switches"] >= presses)  # noqa: B023
        # A latched press is sent once, not again with the next samples.
        assert _hold_until_taken(page, server, token, *KEY_CLOSE)["mode_switches"] == presses

    # Held at a sample, then released and pressed again before the next (the press that
    # waited for the count of the one before went uncounted): the page sends it
    # released, then held, and the server gives the control system a tick without it,
    # then one with it.
    page.evaluate('window.dispatchEvent(new KeyboardEvent("keydown", {code: "KeyM"}))')
    wait(lambda: "mode" in state(server, token)["buttons"])  # a state made from it held
    _tap(page, "KeyM", up_first=True)
    page.evaluate('window.dispatchEvent(new KeyboardEvent("keyup", {code: "KeyM"}))')
    assert _hold_until_taken(page, server, token, *KEY_CLOSE)["mode_switches"] == 5
    page.close()


@pytest.mark.parametrize(
    ("kept", "key", "step"),
    [
        ("2", VIEW_STEP_KEY, 2),
        ("1", VIEW_STEP_KEY, 1),
        ("9", VIEW_STEP_KEY, 2),
        ("x", VIEW_STEP_KEY, 0),
        ("2", "pointandgo-view-step:/api/p/a-participant", 0),
    ],
)
def test_a_tab_whose_view_was_lowered_starts_its_next_page_there(browser, server, sessions, kept, key, step):
    """A page that lowered its view keeps the step in the tab (test_live_page.py's
    starved page); the tab's next page (a study's next trial) starts at that step, its
    view asked for at the lowered pixel ratio from the first, and tells the server so. A
    kept value past the last step is the last; one that is no step, none; a participant's
    step is theirs (these pages are the sandbox's)."""
    page = browser.new_page()
    asked = []

    def view_page(route):
        asked.append(route.request.url)
        route.fulfill(body="<!doctype html><title>no view</title>")

    page.route(VIEW_PAGES, view_page)
    page.add_init_script(remembered_view_step(kept, key))
    token = _open_live(page, server, sessions, "translation")
    wait_for_handlers(page, lambda: len(asked) == 2)  # the seat's view and the view from above
    (seat,) = [url for url in asked if "/inset/" not in url]
    assert ("fixedDpr=0.25" in seat) == (step == 2), seat
    assert not any("fixedDpr" in url for url in asked if "/inset/" in url), "the small view is as it was"
    assert page.evaluate("pointandgoLive.viewStep") == step
    client = wait(lambda: state(server, token)["client"])
    assert client["view_reduced"] == (step > 0)
    page.close()


def test_the_hud_is_written_only_where_it_changes(browser, server, sessions):
    """With the stick held still, the HUD's time moves on (ten states a second) and nothing
    else is written: no field is written again with the text it has (each write has the
    browser paint the page anew; the input's source, written at every sample, had it
    composite 60 frames a second)."""
    page = _viewless_page(browser)
    page.add_init_script(FAKE_GAMEPAD)
    page.add_init_script(COUNT_REWRITES)
    _open_live(page, server, sessions, "banana")
    start = page.evaluate("window.__writes")
    page.wait_for_timeout(2000)
    assert page.evaluate("window.__writes") - start >= 5, "the time moved on"
    assert page.evaluate("window.__rewrites") == []
    page.close()


def test_the_live_page_says_when_its_session_has_ended(browser, server, sessions):
    page = _viewless_page(browser)
    page.add_init_script(COUNT_SOCKETS)
    token = _open_live(page, server, sessions, "translation")
    page.request.delete(f"{server}/api/sessions/{token}")  # the experimenter ends it
    wait(lambda: page.text_content("#hud-connection") == "ended")
    assert page.text_content("#hud-notice") == "This session was closed."  # the server's words
    _after_the_reconnect_delay(page)
    assert page.evaluate("window.__sockets") == 1, "and does not try to reconnect"
    assert page.text_content("#hud-connection") == "ended"
    page.close()


def test_a_page_replaced_by_another_says_so_and_stays_away(browser, server, sessions):
    token = create_session(server, "translation")
    sessions.append(token)
    first, second = _viewless_page(browser), _viewless_page(browser)
    first.add_init_script(COUNT_SOCKETS)
    _connect(first, server, token)
    second.goto(f"{server}/live/{token}")  # it sends input: it drives now
    wait(lambda: first.text_content("#hud-connection") == "ended")
    assert first.text_content("#hud-notice") == "This session is now driven from another page."
    _after_the_reconnect_delay(first)  # had the first page reconnected, it would have taken over again
    assert first.evaluate("window.__sockets") == 1, "it stays away"
    assert second.text_content("#hud-connection") == "connected"
    assert first.text_content("#hud-connection") == "ended"
    first.close()
    second.close()


def test_every_reset_is_announced_as_a_new_trial(browser, server, sessions):
    """A task without a target keeps its instruction: the trial's number tells."""
    page = _viewless_page(browser)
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
    page = _viewless_page(browser)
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
    page = _viewless_page(browser)
    token = _start_from_the_sandbox(page, server, sessions, "banana", "scl")
    start = state(server, token)
    page.locator("#hud h1").click()
    page.keyboard.down("KeyI")
    moved = _moved(server, token, start, 0.01)
    page.keyboard.up("KeyI")
    assert moved["mode_switches"] == 0
    page.close()
