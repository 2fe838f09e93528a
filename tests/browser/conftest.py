"""The browser tests' set-up: Debian's headless Chromium through Playwright, a server
per module, a fake gamepad, and where pictures go.

Screenshots go to each test's temporary folder; `python3 dev.py pictures` runs the
tests marked ``pictures`` with ``--pictures docs/images`` to refresh the README's.
"""

import contextlib
import json
import shutil
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from server.background import running_server
from tests.waiting import until

playwright_api = pytest.importorskip("playwright.sync_api")
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
# WebGL and the page's compositing both on SwiftShader (software GPU) in the GPU
# process, as a browser with a GPU composites. With --disable-gpu the compositing is
# software too: each frame of the 3D view is then read back (glReadPixels) on the
# page's main thread, which waits for SwiftShader to finish drawing; traced here, that
# wait was 9.6 s of 10.5 s of main-thread work, and the page sent input ~6 times a
# second. SOFTWARE_COMPOSITING is that worst case, for the test that shows it.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
SOFTWARE_COMPOSITING = ["--disable-gpu"]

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


def pytest_addoption(parser):
    parser.addoption(
        "--pictures",
        metavar="DIR",
        default=None,
        help="write the browser tests' screenshots into DIR (dev.py pictures: docs/images)",
    )


def pytest_configure(config):
    config.addinivalue_line("markers", "pictures: takes a screenshot for the README (dev.py pictures)")


@pytest.fixture
def picture(request, tmp_path):
    """The path to save a screenshot ``name`` at: the test's temporary folder, or the
    folder given by --pictures."""
    folder = request.config.getoption("--pictures")

    def path(name: str) -> str:
        where = Path(folder) if folder else tmp_path
        where.mkdir(parents=True, exist_ok=True)
        return str(where / name)

    return path


def wait(condition):
    """Pages here are slow (software WebGL starves their scripts): wait long, poll gently."""
    return until(condition, timeout_s=20.0, poll_s=0.1)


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
        yield launched
    finally:
        launched.close()


@pytest.fixture(scope="module")
def browser(playwright):
    with chromium(playwright) as launched:
        yield launched


@pytest.fixture(scope="module")
def server():
    with running_server() as url:
        yield url
