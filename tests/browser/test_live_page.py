"""The live page in a real browser: Debian's headless Chromium, driven by Playwright.

A fake gamepad (navigator.getGamepads overridden by an init script, which
applies inside the viewer's frame too) pushes forward, presses a button; the
keyboard fallback moves the arm. Effects and counts are asserted, not rates:
WebGL is software-rendered here and starves the page's JavaScript.
"""

import json
import shutil
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from server.background import running_server
from tests.waiting import until

playwright_api = pytest.importorskip("playwright.sync_api")
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
SCREENSHOTS = Path(__file__).resolve().parents[2] / "docs" / "images"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]

FAKE_GAMEPAD = """
window.__pad = {id: "fake flight stick", mapping: "", axes: [0, 0, 0, 0], pressed: Array(8).fill(false)};
Navigator.prototype.getGamepads = function () {
  const pad = (window.top && window.top.__pad) || window.__pad;
  return [{
    id: pad.id, index: 0, connected: true, mapping: pad.mapping, timestamp: performance.now(),
    axes: pad.axes.slice(),
    buttons: pad.pressed.map((p) => ({pressed: p, touched: p, value: p ? 1 : 0})),
  }];
};
"""


def _state(server, token):
    with urllib.request.urlopen(f"{server}/api/sessions/{token}/state", timeout=10) as response:
        return json.loads(response.read())


def _until(condition):
    """Pages here are slow (software WebGL starves their scripts): wait long, poll gently."""
    return until(condition, timeout_s=20.0, poll_s=0.1)


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail(f"no Chromium at {CHROMIUM}: install Debian's chromium (.ci/run does)")
    with playwright_api.sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield launched
        launched.close()


@pytest.fixture(scope="module")
def server():
    with running_server() as url:
        yield url


def test_sandbox_lists_every_scene_and_system(browser, server):
    page = browser.new_page(viewport={"width": 1100, "height": 700})
    page.goto(server)
    scenes = page.locator("input[name=scene]").evaluate_all("els => els.map(e => e.value)")
    systems = page.locator("input[name=system]").evaluate_all("els => els.map(e => e.value)")
    assert scenes == ["banana", "cereal", "cabinet", "rotation", "translation"]
    assert systems == ["cartesian", "png", "png-vel"]
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SCREENSHOTS / "sandbox.png"))
    page.close()


def test_gamepad_and_keyboard_drive_the_arm(browser, server):
    context = browser.new_context(viewport={"width": 1280, "height": 760})
    context.add_init_script(FAKE_GAMEPAD)
    page = context.new_page()
    page.goto(server)
    page.check("input[value=rotation]")
    page.check("input[value=png]")
    page.click("button[type=submit]")
    page.wait_for_url("**/live/*")
    token = page.url.rstrip("/").split("/")[-1]
    _until(lambda: page.text_content("#hud-connection") == "connected")
    start = _state(server, token)

    # Forward on the stick: the browser's y axis is + toward the user, so -1 is forward.
    page.evaluate("window.__pad.axes[1] = -1")
    moved = _until(
        lambda: (
            (s := _state(server, token))
            and np.linalg.norm(np.subtract(s["pinch_pos"], start["pinch_pos"])) > 0.05
            and s
        )
    )
    page.evaluate("window.__pad.axes[1] = 0")
    step = np.subtract(moved["pinch_pos"], start["pinch_pos"])
    along = step @ np.array(start["z3"])
    assert along > 0.9 * np.linalg.norm(step), "the pinch point went along z3"
    assert abs(step[2]) < 0.005

    # A press of button 0 switches the mode once.
    page.evaluate("window.__pad.pressed[0] = true")
    _until(lambda: _state(server, token)["mode_switches"] >= 1)
    page.evaluate("window.__pad.pressed[0] = false")
    time.sleep(0.5)
    assert _state(server, token)["mode_switches"] == 1
    _until(lambda: page.text_content("#hud-mode") == "rotation")

    # Back to translation, then the keyboard: hold K (back; the stick's push may
    # have taken the gripper up to the board, as the slow page lets it run on).
    page.evaluate("window.__pad.pressed[0] = true")
    _until(lambda: _state(server, token)["mode_switches"] == 2)
    page.evaluate("window.__pad.pressed[0] = false")
    before = _state(server, token)
    page.locator("#hud h2").click()  # focus on the page, away from the buttons
    page.keyboard.down("KeyK")
    back = _until(
        lambda: (
            (s := _state(server, token))
            and np.linalg.norm(np.subtract(s["pinch_pos"], before["pinch_pos"])) > 0.03
            and s
        )
    )
    page.keyboard.up("KeyK")
    assert np.subtract(back["pinch_pos"], before["pinch_pos"]) @ np.array(before["z3"]) < -0.025
    page.screenshot(path=str(SCREENSHOTS / "live.png"))
    context.close()


def test_joystick_check_shows_the_mapped_stick_and_saves_the_mapping(browser, server):
    context = browser.new_context()
    context.add_init_script(FAKE_GAMEPAD)
    page = context.new_page()
    page.goto(f"{server}/joystick")
    page.evaluate("window.__pad.axes[1] = -0.8")  # pushed forward
    _until(lambda: float(page.text_content("#out-y")) > 0.5)
    assert "fake flight stick" in page.text_content("#device")
    # Invert y, save: the same push now reads backward, and the mapping survives a reload.
    page.check("input[name=y-invert]")
    page.click("#mapping button[type=submit]")
    _until(lambda: float(page.text_content("#out-y")) < -0.5)
    page.reload()
    assert page.is_checked("input[name=y-invert]")
    page.evaluate("window.__pad.axes[1] = -0.8")
    _until(lambda: float(page.text_content("#out-y")) < -0.5)
    # A dead zone: small deflections read 0.
    page.evaluate("window.__pad.axes[1] = -0.05")
    _until(lambda: float(page.text_content("#out-y")) == 0.0)
    page.click("#forget")
    assert not page.is_checked("input[name=y-invert]")
    context.close()


def test_a_standard_gamepad_twists_with_the_right_stick_or_the_bumpers(browser, server):
    context = browser.new_context()
    context.add_init_script(FAKE_GAMEPAD)
    context.add_init_script("window.__pad.id = 'fake gamepad'; window.__pad.mapping = 'standard'")
    page = context.new_page()
    page.goto(f"{server}/joystick")

    def twist():
        return float(page.text_content("#out-twist"))

    page.evaluate("window.__pad.axes[2] = 0.8")  # right stick to the right: clockwise
    _until(lambda: twist() < -0.5)
    page.evaluate("window.__pad.axes[2] = 0")
    page.evaluate("window.__pad.pressed[4] = true")  # left bumper: counter-clockwise, full rate
    _until(lambda: twist() == 1.0)
    page.evaluate("window.__pad.pressed[4] = false; window.__pad.pressed[5] = true")
    _until(lambda: twist() == -1.0)
    assert page.text_content("#out-buttons") == "-", "the bumpers are not also mode or gripper buttons"
    context.close()


def test_the_live_page_says_when_its_session_has_ended(browser, server):
    body = json.dumps({"scene": "translation", "system": "png"}).encode()
    created = urllib.request.Request(f"{server}/api/sessions", body, {"content-type": "application/json"})
    with urllib.request.urlopen(created, timeout=30) as response:
        token = json.loads(response.read())["token"]
    page = browser.new_page()
    page.goto(f"{server}/live/{token}")
    _until(lambda: page.text_content("#hud-connection") == "connected")
    closed = urllib.request.Request(f"{server}/api/sessions/{token}", method="DELETE")
    urllib.request.urlopen(closed, timeout=30)  # the experimenter ends it
    _until(lambda: page.text_content("#hud-connection").startswith("ended"))
    time.sleep(1.5)
    assert page.text_content("#hud-connection").startswith("ended"), "and does not try to reconnect"
    page.close()
