"""The browser tests' set-up: Debian's headless Chromium through Playwright, a server
per module, a fake gamepad, and where pictures go.

Screenshots are taken only with ``--pictures``: `python3 dev.py pictures` runs the tests
marked ``pictures`` with ``--pictures docs/images`` to refresh the README's (and to look
at). A test run takes none: a photograph asserts nothing, and one of a page whose 3D view
is drawn in software took 11 s.
"""

import contextlib
import json
import re
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from server.background import running_server
from tests.browser.chromium import CHROMIUM, CHROMIUM_ARGS
from tests.waiting import until

playwright_api = pytest.importorskip("playwright.sync_api")

# navigator.getGamepads overridden in every frame (the viewer's too); the top page's
# window.__pad is the one pad's state, which a test changes with page.evaluate.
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
STANDARD_GAMEPAD = "window.__pad.id = 'fake gamepad'; window.__pad.mapping = 'standard'"

VIEW_PAGES = re.compile(r"/viewer/")
"""The 3D views' pages (the live page's two iframes)."""
STAND_IN_VIEW = """<!doctype html><title>stand-in view</title><canvas width="64" height="48"></canvas>
<script>
  const context = document.querySelector("canvas").getContext("2d");
  (function draw() {
    context.fillStyle = "#dde"; context.fillRect(0, 0, 64, 48);
    context.fillStyle = "#246"; context.fillRect(16, 12, 32, 24);
    requestAnimationFrame(draw);
  })();
</script>"""
"""A 3D view's page stood in for by a canvas of two colours drawn at every animation
frame: the live page takes it for a view that has drawn its scene (web/static/view-frames.js
``whenDrawn``), without the WebGL drawn in software that slows a page here."""


COUNT_REWRITES = """
window.__writes = 0;
window.__rewrites = [];
document.addEventListener("DOMContentLoaded", () => {
  const seen = new Map([...document.querySelectorAll("[id]")].map((e) => [e, e.textContent]));
  new MutationObserver((records) => {
    for (const record of records) {
      const node = record.target.nodeType === Node.ELEMENT_NODE ? record.target : record.target.parentElement;
      const element = node && node.closest("[id]");
      if (!element || !seen.has(element)) continue;
      window.__writes += 1;
      if (element.textContent === seen.get(element)) window.__rewrites.push(element.id);
      seen.set(element, element.textContent);
    }
  }).observe(document.body, { childList: true, characterData: true, subtree: true });
});
"""
"""Counts the writes into a page's elements that have an id, present from its start
(``window.__writes``), and lists those that left the element's text as it was
(``window.__rewrites``): the browser lays out and paints a page again for each write,
a rewrite too, and the live page's rewrite of one HUD field at every animation frame
kept a core of this machine busy compositing (web/static/text.js)."""


DESKTOP = {"width": 960, "height": 600}
"""A small desktop's screen for the pages that draw a 3D view (wider than the page's narrow
layout, 50rem): SwiftShader's work goes with the pixels it draws, 40 % fewer than at
1280 by 720, Playwright's default."""

VIEW_STEP_KEY = "pointandgo-view-step:sandbox"
"""Where a tab keeps how far its sandbox pages lowered their 3D view (web/static/live.js;
a study's pages keep it per participant, ``pointandgo-view-step:/api/p/<token>``)."""


def remembered_view_step(step: str, key: str = VIEW_STEP_KEY) -> str:
    """An init script that puts ``step`` in the tab's sessionStorage as the step its
    earlier pages lowered the view to (the last is 2: a frame cap and viser's fixedDpr)."""
    return f"sessionStorage.setItem({json.dumps(key)}, {json.dumps(step)})"


def stand_in_views(target) -> None:
    """Answer every 3D view's page that ``target`` (a page or a context) asks for with
    STAND_IN_VIEW."""
    target.route(VIEW_PAGES, lambda route: route.fulfill(body=STAND_IN_VIEW, content_type="text/html"))


def pytest_addoption(parser):
    parser.addoption(
        "--pictures",
        metavar="DIR",
        default=None,
        help="write the browser tests' screenshots into DIR (dev.py pictures: docs/images)",
    )


def pytest_configure(config):
    config.addinivalue_line("markers", "pictures: takes a screenshot for the README (dev.py pictures)")
    config.addinivalue_line(
        "markers", "view3d: draws viser's 3D view (in software here): run on its own, one test at a time"
    )


SCREENSHOT_TIMEOUT_MS = 90_000
"""A screenshot of a page whose 3D view is drawn in software, on a loaded machine."""


@pytest.fixture
def picture(request):
    """``picture(page, name)``: with --pictures, a screenshot of ``page`` saved as ``name``
    in that folder (or in ``into``), and its path; without, none is taken (None)."""
    folder = request.config.getoption("--pictures")

    def take(page, name: str, into: Path | None = None) -> Path | None:
        if not folder:
            return None
        where = into or Path(folder)
        where.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(where / name), timeout=SCREENSHOT_TIMEOUT_MS)
        return where / name

    return take


WAIT_TIMEOUT_S = 60.0
"""How long a page's effect may take: software WebGL starves the page's script, and on a
loaded two-core machine a page with its 3D view took over 30 s to answer a query."""
PAGE_TIMEOUT_MS = 1000 * WAIT_TIMEOUT_S
"""Playwright's own wait for an element or an action (its default: 30 s)."""


def wait(condition):
    """Pages here are slow (software WebGL starves their scripts): wait long, poll gently."""
    return until(condition, timeout_s=WAIT_TIMEOUT_S, poll_s=0.1)


def wait_for_handlers(page, condition):
    """:func:`wait` for ``condition()`` on what ``page``'s handlers (its routes, its
    ``on`` events) have recorded. Playwright's sync API runs them only inside its own
    calls, so each poll makes one: else a request the page makes after the last call
    is never answered, and nothing it records is seen."""
    return wait(lambda: page.wait_for_timeout(1) or condition())


class PatientBrowser:
    """A launched browser whose pages and contexts wait PAGE_TIMEOUT_MS, not 30 s."""

    def __init__(self, browser):
        self._browser = browser

    def new_page(self, **options):
        page = self._browser.new_page(**options)
        page.set_default_timeout(PAGE_TIMEOUT_MS)
        return page

    def new_context(self, **options):
        context = self._browser.new_context(**options)
        context.set_default_timeout(PAGE_TIMEOUT_MS)
        return context

    def __getattr__(self, name):
        return getattr(self._browser, name)


def state(server, token):
    with urllib.request.urlopen(f"{server}/api/sessions/{token}/state", timeout=10) as response:
        return json.loads(response.read())


def create_session(server, scene, system="png"):
    body = json.dumps({"scene": scene, "system": system}).encode()
    request = urllib.request.Request(f"{server}/api/sessions", body, {"content-type": "application/json"})
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.loads(response.read())["token"]


def delete_session(server, token):
    request = urllib.request.Request(f"{server}/api/sessions/{token}", method="DELETE")
    with contextlib.suppress(urllib.error.HTTPError):  # already ended: nothing to do
        urllib.request.urlopen(request, timeout=30)


@pytest.fixture
def sessions(server):
    """Tokens of the sessions a test starts (add them to the list), ended after it: a
    session left running costs the next tests a share of this machine's two cores."""
    tokens = []
    yield tokens
    for token in tokens:
        delete_session(server, token)


@pytest.fixture(scope="module")
def playwright():
    """Per module: Playwright's sync API keeps an event loop running in the main
    thread while it is open, and asyncio.run() in later tests (tests/server) would
    refuse to start beside it."""
    if not Path(CHROMIUM).exists():
        pytest.fail(f"no Chromium at {CHROMIUM}: `python3 dev.py test` installs it (Debian's chromium)")
    with playwright_api.sync_playwright() as running:
        yield running


@contextlib.contextmanager
def chromium(playwright, *extra_args):
    """Debian's Chromium, headless, with CHROMIUM_ARGS and ``extra_args``."""
    args = [*CHROMIUM_ARGS, *extra_args]
    launched = playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=args)
    try:
        yield PatientBrowser(launched)
    finally:
        launched.close()


@pytest.fixture(scope="module")
def browser(playwright):
    with chromium(playwright) as launched:
        yield launched


BROWSER_SANDBOX = {"POINTANDGO_SANDBOX_SESSIONS_PER_ADDRESS": "4"}
"""Every page of these tests comes from one address (loopback): it may hold all four of
the sandbox's places (its share of the default 8)."""


@pytest.fixture(scope="module")
def server():
    with running_server(environment=BROWSER_SANDBOX) as url:
        yield url
