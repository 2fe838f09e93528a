"""The live page's two 3D views and its camera (issue 18, items 2 and 4), in Debian's
headless Chromium: the view from above beside the seat's, swapped and enlarged by the
participant (and reported to the server); "Reset view"; viser's own panel never shown,
in the page's frames nor on a phone-sized screen.

One server, one session and one live page for the module (the views draw in software
here, and a page with its 3D views takes tens of seconds to start).
"""

import base64
import contextlib
import io

import numpy as np
import pytest
from PIL import Image

from tests.browser.conftest import create_session, delete_session, state, wait

pytestmark = pytest.mark.view3d  # one at a time, after the other tests (dev.py test)

SHOWN = """(id) => {
  const frame = document.getElementById(id);
  const doc = frame ? frame.contentDocument : document;
  const shown = (el) => {
    const box = el.getBoundingClientRect(), style = doc.defaultView.getComputedStyle(el);
    return box.width > 0 && box.height > 0 && style.visibility !== "hidden" && style.display !== "none";
  };
  const root = doc.getElementById("root");
  if (!root || !doc.querySelector("canvas")) return null;  // viser's client has not started yet
  const seen = [...root.querySelectorAll("*")].filter((el) => el.tagName !== "CANVAS" && shown(el)
    && [...el.childNodes].some((n) => n.nodeType === Node.TEXT_NODE && n.textContent.trim()));
  return {
    canvas: [...doc.querySelectorAll("canvas")].some(shown),
    texts: seen.map((el) => el.textContent.trim()),
    controls: [...root.querySelectorAll("button, input, select, textarea")].filter(shown).length,
    panelInPage: [...doc.querySelectorAll("button")].some((b) => b.textContent.trim() === "Reset View"),
  };
}"""
"""What a view's frame (or a view page itself, for None) shows: its canvas, any text and
any control seen; and whether viser's panel (its "Reset View") is in the page, unseen."""


SETTLED = "() => pointandgoLive.viewStep === 2 || pointandgoLive.sendHz >= 30"
"""The page's view is as it will stay: lowered to its last step, or fast enough."""


@contextlib.contextmanager
def live_page(browser, server):
    """A session and its live page at a desktop size, both views started."""
    token = create_session(server, "banana")
    page = browser.new_page(viewport={"width": 1280, "height": 760})
    page.goto(f"{server}/live/{token}")
    wait(lambda: page.text_content("#hud-connection") == "connected")
    # A starved page lowers its view, reloading it once at the last step (web/static/live.js):
    # the tests begin after that, or once the page keeps the stick's rate.
    wait(lambda: page.evaluate(SETTLED))
    for frame in ("view", "view-above"):
        wait(lambda frame=frame: (seen := page.evaluate(SHOWN, frame)) and seen["panelInPage"])
    try:
        yield page, token
    finally:
        page.close()
        delete_session(server, token)


@pytest.fixture(scope="module")
def live(browser, server):
    """The module's session and its live page."""
    with live_page(browser, server) as live:
        yield live


def test_the_second_view_is_there_and_the_participant_can_swap_and_enlarge_it(live, server):
    page, token = live
    above = page.locator("#view-above")
    assert "inset/?initialCameraPosition=" in above.evaluate("f => f.contentWindow.location.href")
    assert page.get_attribute(".views", "data-layout") == "inset"
    small = above.bounding_box()
    seat = page.locator("#view").bounding_box()
    assert small["width"] < seat["width"] / 2, "the view from above is inset, small"
    page.click("#view-enlarge")
    assert page.get_attribute(".views", "data-layout") == "enlarged"
    assert above.bounding_box()["width"] > small["width"] * 1.3
    page.click("#view-swap")
    assert page.get_attribute(".views", "data-layout") == "swapped"
    assert page.get_attribute("#view-swap", "aria-pressed") == "true"
    assert above.bounding_box()["width"] > page.locator("#view").bounding_box()["width"] * 2
    wait(lambda: (state(server, token)["client"] or {}).get("layout") == "swapped")
    page.click("#view-swap")
    page.click("#view-enlarge")
    assert page.get_attribute(".views", "data-layout") == "inset"


def test_vissers_panel_is_never_shown_in_the_pages_views(live):
    page, _ = live
    for frame in ("view", "view-above"):  # the view from above is narrow: viser's phone layout
        # (waited for: a page that has become slow since lowers its view, and reloads it)
        seen = wait(lambda frame=frame: page.evaluate(SHOWN, frame))
        assert seen["canvas"], f"#{frame} shows its scene"
        assert seen["texts"] == [], f"#{frame} shows no text of viser's"
        assert seen["controls"] == 0, f"#{frame} shows no control of viser's"


def test_vissers_panel_is_never_shown_on_a_phone(browser, live, server):
    _, token = live
    phone = browser.new_page(viewport={"width": 390, "height": 844})
    try:
        phone.goto(f"{server}/viewer/{token}/")
        seen = wait(lambda: (seen := phone.evaluate(SHOWN, None)) and seen["panelInPage"] and seen)
    finally:
        phone.close()
    assert seen["canvas"]
    assert seen["texts"] == [], "no socket address, no Save Canvas, no Dev Settings"
    assert seen["controls"] == 0


CANVAS_PICTURE = """() => {
  const canvases = [...document.getElementById("view").contentDocument.querySelectorAll("canvas")];
  const canvas = canvases.reduce((a, b) => (b.width * b.height > a.width * a.height ? b : a));
  return canvas.toDataURL("image/png").split(",")[1];
}"""
"""The seat's view as drawn, read from its canvas (a screenshot waits for the page to be
still, which a page drawing in software here seldom is)."""


def _picture(page):
    png = base64.b64decode(page.evaluate(CANVAS_PICTURE))
    return np.asarray(Image.open(io.BytesIO(png)).convert("L").resize((160, 120)), dtype=float)


def _differs(picture, start, more_than=-1.0, less_than=float("inf")):
    """(picture,) if its mean difference from ``start`` (grey levels) is in range, else None."""
    difference = float(np.abs(picture - start).mean())
    return (picture,) if more_than < difference < less_than else None


def _settled(page):
    """(picture,) once the seat's view stays the same for half a second, else None: after
    the tests before have swapped and enlarged the views, its canvas takes a moment to
    come back to its size (a picture taken meanwhile is framed otherwise, and no reset
    comes back to it)."""
    before = _picture(page)
    page.wait_for_timeout(500)
    return _differs(_picture(page), before, less_than=0.5)


def turned_and_reset(page) -> None:
    """The seat's view turned by a drag, and "Reset view" turns it back to where it was."""
    (start,) = wait(lambda: _settled(page))
    box = page.locator("#view").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 200, y + 40, steps=8)
    page.mouse.up()
    (turned,) = wait(lambda: _differs(_picture(page), start, more_than=5.0))
    assert page.evaluate("PointAndGoViewLayout.resetSeat()"), "viser's own Reset View is in the view's page"
    page.click("#view-reset")
    (back,) = wait(lambda: _differs(_picture(page), start, less_than=2.0))
    assert np.abs(back - start).mean() < np.abs(turned - start).mean() / 3
