"""The live page in a real browser: Debian's headless Chromium, driven by Playwright.

The tests here have the real 3D view: every press arrives from a page that draws it,
a starved page lowers it, its cues reach the page's viser client. Effects and counts
are asserted, not rates nor the test's own sleeps: the 3D view is drawn in software
(SwiftShader) on a shared two-core machine, so a press is counted "once" at a state
made from a later input, and the page's send rate is a benchmark's figure
(benchmarks/live_page.py). What needs no view drawn (the fake gamepad's and the
keyboard's drive, the page's notices) is in test_live_page_without_view.py, beside
the other tests, and uses the helpers here.
"""

import numpy as np
import pytest
import zstandard

from tests.browser.chromium import SOFTWARE_COMPOSITING
from tests.browser.conftest import (
    DESKTOP,
    VIEW_STEP_KEY,
    chromium,
    create_session,
    remembered_view_step,
    state,
    wait,
    wait_for_handlers,
)

pytestmark = pytest.mark.view3d  # one at a time, after the other tests (dev.py test)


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


COUNT_SOCKETS = """
window.__sockets = 0;
const NativeWebSocket = window.WebSocket;
window.WebSocket = class extends NativeWebSocket {
  constructor(...args) {
    super(...args);
    window.__sockets += 1;
  }
};
"""
"""Counts the websockets a page opens (the live page's own: each frame has its own count)."""
RECONNECT_DELAY_MS = 1000
"""live.js tries again this long after a connection drops (setTimeout(connect, 1000))."""


def _after_the_reconnect_delay(page):
    """Return once a timer of the page set now, longer than its reconnect delay, has
    fired: a reconnect the page had scheduled when its socket closed came first (timers
    fire in the order of their deadlines), however starved the page is."""
    page.evaluate("(ms) => new Promise((done) => setTimeout(done, ms))", 2 * RECONNECT_DELAY_MS)


def _hold_until_taken(page, server, token, hold, release):
    """Hold the close button (``hold`` and ``release`` run in the page) until a state is
    made from a sample that has it: by then the server has taken every sample the page
    sent before, each press with it; that state."""
    page.evaluate(hold)
    taken = wait(lambda: (s := state(server, token)) and "close" in s["buttons"] and s)
    page.evaluate(release)
    return taken


PAD_CLOSE = ("window.__pad.pressed[2] = true", "window.__pad.pressed[2] = false")
"""The fake flight stick's close button (button 2), held and released."""
KEY_CLOSE = tuple(
    f'window.dispatchEvent(new KeyboardEvent("{kind}", {{code: "KeyC"}}))' for kind in ("keydown", "keyup")
)
"""The close key (C), held and released."""


def _moved(server, token, start, metres):
    """The first state whose pinch point is more than ``metres`` from ``start``'s."""
    return wait(
        lambda: (
            (s := state(server, token))
            and np.linalg.norm(np.subtract(s["pinch_pos"], start["pinch_pos"])) > metres
            and s
        )
    )


def _tap(page, code, up_first=False):
    """A key that goes down and up (``up_first``: up and down again) within one task of
    the page: no sample falls between the two, as when a starved page samples rarely."""
    page.evaluate(
        """([code, kinds]) => {
          for (const kind of kinds) window.dispatchEvent(new KeyboardEvent(kind, {code}));
        }""",
        [code, ["keyup", "keydown"] if up_first else ["keydown", "keyup"]],
    )


@pytest.mark.parametrize("compositing", ["gpu", "software"])
def test_with_the_real_view_every_press_arrives(playwright, server, sessions, compositing):
    """The issue's presses (400 ms and 60 ms) and a push, on a page whose 3D view is
    drawn by SwiftShader, composited on the (software) GPU as a browser with a GPU
    does, or in software (the worst case: see tests/browser/chromium.py). Each press
    counts, once; the push moves the arm. How fast the page sends, and how far a 2 s
    push goes, the machine's load sets: benchmarks/live_page.py prints them."""
    extra_args = SOFTWARE_COMPOSITING if compositing == "software" else []
    with chromium(playwright, *extra_args) as browser:
        page = browser.new_page(viewport=DESKTOP)
        token = _open_live(page, server, sessions, "banana")  # free space ahead
        wait(lambda: state(server, token)["client"] is not None)  # the page reports its rate
        page.locator("#hud h1").click()
        for presses, hold_ms in enumerate((400, 60, 400, 60), start=1):
            page.keyboard.press("KeyM", delay=hold_ms)
            # Counted before the next (two presses between two of a starved page's
            # samples are one latched press, a set of buttons, by design); the next may
            # come before the page has sampled this one's release, and counts too.
            wait(lambda: state(server, token)["mode_switches"] >= presses)  # noqa: B023

        before = state(server, token)  # an even number of switches: translation again
        page.keyboard.down("KeyI")
        # Made from samples sent after the last press: had any press been sent again,
        # the count would be past 4 by now.
        pushed = _moved(server, token, before, 0.01)
        page.keyboard.up("KeyI")
    assert pushed["mode_switches"] == 4, "each press once"


BUSY = "setInterval(() => { const end = performance.now() + 80; while (performance.now() < end); }, 100)"


def test_a_starved_page_says_so_and_lowers_what_its_view_costs(browser, server, sessions):
    page = browser.new_page(viewport=DESKTOP)
    token = _open_live(page, server, sessions, "translation")
    # Keep the page's thread busy 80 ms in every 100 (as a slow 3D view does): it
    # cannot sample 30 times a second.
    page.evaluate(BUSY)
    wait(lambda: page.is_visible("#hud-notice"))  # first its frames are capped ...
    assert "too slow" in page.text_content("#hud-notice")
    assert page.evaluate("document.getElementById('view').contentWindow.pointandgoFrameCap.maxFps") == 20
    wait(
        lambda: "fixedDpr=" in page.evaluate("document.getElementById('view').contentWindow.location.search")
    )  # ... then viser's pixel ratio
    assert page.evaluate("history.length") == 2, "the view's reload adds no entry to the history (issue 18)"
    assert page.evaluate(f"sessionStorage.getItem('{VIEW_STEP_KEY}')") == "2", "kept for the tab's next page"
    client = wait(lambda: (c := state(server, token)["client"]) and c["view_reduced"] and c)
    assert client["send_hz"] < 30
    assert client["slow_s"] > 1.0
    page.close()


def test_the_hud_shows_the_trial_the_gripper_and_the_robot(browser, server, sessions):
    token = create_session(server, "rotation")
    sessions.append(token)
    page = browser.new_page(viewport=DESKTOP)
    page.add_init_script(remembered_view_step("2"))  # the view drawn cheaply, never reloaded
    cues = _cue_nodes_received(page)
    served = page.request.get(f"{server}/live/{token}").text()
    assert state(server, token)["instruction"] in served, "in the page as served, before any script"
    _connect(page, server, token)
    # The view's cues, the jaws marked and the drop to the table, reach the page's viser client.
    wait_for_handlers(page, lambda: cues == set(CUE_NODES))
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
        trial = state(server, token)["trial"]
        page.click("#reset")
        reset = wait(lambda: (s := state(server, token))["trial"] > trial and s)  # noqa: B023
        if (instruction := reset["instruction"]) != first:
            break
    assert instruction != first
    wait(lambda: region.text_content() == f"New trial. {instruction}")
    assert page.text_content("#instruction") == instruction
    # The page stops sending: the server says input is stale, and the HUD says so.
    page.evaluate("window.pointandgoInput.onSample = () => {}")
    wait(lambda: page.text_content("#hud-robot").startswith("stopped"))
    page.close()


CUE_NODES = (b"/cues/jaw_line", b"/cues/drop_line", b"/cues/drop_mark")
"""The view's cue nodes (server/live/cue_nodes.py), named in viser's messages."""


def _cue_nodes_received(page) -> set[bytes]:
    """The cue nodes named so far in what the page's view socket received (filled in as
    frames arrive). A viser frame is its msgpack's size, its compressed size (8 bytes
    each, little-endian), the msgpack compressed with zstd, then binary buffers."""
    named: set[bytes] = set()

    def frame(payload: str | bytes) -> None:
        if isinstance(payload, bytes):
            size = int.from_bytes(payload[8:16], "little")
            messages = zstandard.ZstdDecompressor().decompress(payload[16 : 16 + size])
            named.update(name for name in CUE_NODES if name in messages)

    page.on("websocket", lambda socket: "/viewer/" in socket.url and socket.on("framereceived", frame))
    return named
