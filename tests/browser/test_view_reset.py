"""The live page's "Reset view" (issue 18, item 4) in Debian's headless Chromium, on a
server and a page of its own (tests/browser/test_views.py holds the other view tests,
and the page whose view starts lowered to its last step: at 10 frames a second at most,
never reloaded). The view is drawn in software here, so this test

- takes a picture as the view's only once it has drawn several frames without a change
  (a view that draws nothing for a second is not at rest: it may still be loading; a
  picture of a half-loaded scene is one no reset comes back to), never of a blank
  canvas (one colour all over: made, not yet drawn on), nor of the scene drawn before
  its room light (the room behind the table black, all of it darker);
- holds the drag until the view has turned, as a hand does (viser's camera controls
  turn the view by the pointer's travel at their next frame: a drag let go before it
  is lost).
"""

import base64
import io
import time

import numpy as np
import pytest
from PIL import Image

from tests.browser.conftest import WAIT_TIMEOUT_S, wait
from tests.browser.test_views import live_page

pytestmark = pytest.mark.view3d  # one at a time, after the other tests (dev.py test)

CANVAS_PICTURE = """() => {
  const doc = document.getElementById("view").contentDocument;
  const canvases = doc ? [...doc.querySelectorAll("canvas")] : [];
  if (!canvases.length) return null;  // viser has not drawn yet
  const canvas = canvases.reduce((a, b) => (b.width * b.height > a.width * a.height ? b : a));
  return canvas.toDataURL("image/png").split(",")[1];
}"""
"""The seat's view as drawn, read from its canvas (a screenshot waits for the page to be
still, which a page drawing in software here seldom is)."""

WATCH = """() => {
  const view = document.getElementById("view").contentWindow;
  if (view.__frames !== undefined) return;
  view.__frames = 0;
  const request = view.requestAnimationFrame.bind(view);
  view.requestAnimationFrame = (callback) => request((time) => { view.__frames += 1; callback(time); });
}"""
FRAMES = "() => document.getElementById('view').contentWindow.__frames ?? null"
"""The seat view page's animation frames since WATCH (null had it reloaded)."""

VISER_RESET = """() => [...document.getElementById("view").contentDocument.querySelectorAll("button")]
  .some((button) => button.textContent.trim() === "Reset View")"""
"""Whether viser's own (hidden) "Reset View" is in the seat view's page, not pressed."""

REST_FRAMES = 5
"""Frames drawn without a change that make a view at rest."""
SAME = 0.5
"""Two pictures of the view this close (mean grey levels) are the same."""
UNLIT = 10.0
"""The room behind the table, the picture's top tenth, is darker than this (mean grey
levels) only before the room's light has loaded: 0.2 then, 35 to 91 after (at the start
and turned)."""
PUT_BACK = 0.1
"""A view put back differs from its start by at most this fraction of what the turn made
it differ (here a turn made 50 grey levels, and the view put back differed by 1.6: the
scene's own small moves, software drawing's noise)."""


def test_reset_view_puts_the_turned_seat_view_back(browser, server):
    """The seat's view turned by a drag, and "Reset view" turns it back to where it was."""
    with live_page(browser, server) as (page, _):
        page.evaluate(WATCH)
        start = _at_rest(page)
        box = page.locator("#view").bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.mouse.move(x, y)
        page.mouse.down()
        try:
            page.mouse.move(x + 200, y + 40, steps=8)
            wait(lambda: _differs(_picture(page), start, more_than=5.0))
        finally:
            page.mouse.up()
        # At rest before Reset view: a drag past the bounds is put back by the server, and a
        # correction that comes after Reset view undoes it (docs/architecture.md, "The 3D view").
        turned = _at_rest(page)
        assert _differs(turned, start, more_than=5.0), "the drag turned the view"
        assert page.evaluate(VISER_RESET), "viser's own Reset View, which the page's button presses, is there"
        page.click("#view-reset")
        turn = float(np.abs(turned - start).mean())
        closest = turn

        def put_back() -> bool:
            nonlocal closest
            seen = _picture(page)
            if seen is None:
                return False
            closest = min(closest, float(np.abs(seen - start).mean()))
            return closest < PUT_BACK * turn

        try:
            wait(put_back)
        except AssertionError as error:
            raise AssertionError(
                f"{error}: the view came within {closest:.2f} grey levels of its start, and "
                f"{PUT_BACK * turn:.2f} is put back (the turn: {turn:.2f})"
            ) from None
        assert page.evaluate(FRAMES) is not None, "the view was never reloaded"


def _at_rest(page):
    """The seat's view once it has drawn REST_FRAMES frames, over a second at least,
    without a change."""
    deadline = time.monotonic() + WAIT_TIMEOUT_S
    while time.monotonic() < deadline:
        frames, since, picture = page.evaluate(FRAMES), time.monotonic(), _picture(page)
        while picture is not None and time.monotonic() < deadline:
            page.wait_for_timeout(250)
            seen = _picture(page)
            if not _differs(seen, picture, less_than=SAME):
                break
            if page.evaluate(FRAMES) - frames >= REST_FRAMES and time.monotonic() - since >= 1.0:
                return seen
        page.wait_for_timeout(250)  # the canvas not there yet, or the view changed
    raise AssertionError(f"the seat's view was never at rest in {WAIT_TIMEOUT_S} s")


def _picture(page):
    data = page.evaluate(CANVAS_PICTURE)
    if data is None:
        return None
    png = base64.b64decode(data)
    picture = np.asarray(Image.open(io.BytesIO(png)).convert("L").resize((160, 120)), dtype=float)
    # One colour all over is a canvas viser has made and not yet drawn the scene on; a black
    # room behind the table is a scene drawn before its room light (the environment map)
    # has loaded, all of it darker. Under load each lasts for seconds, long enough to pass
    # for a view at rest, and no reset comes back to either.
    unlit = picture[: len(picture) // 10].mean() < UNLIT
    return None if np.ptp(picture) == 0 or unlit else picture


def _differs(picture, start, more_than=-1.0, less_than=float("inf")):
    """(picture,) if its mean difference from ``start`` (grey levels) is in range, else None."""
    if picture is None:
        return None
    difference = float(np.abs(picture - start).mean())
    return (picture,) if more_than < difference < less_than else None
