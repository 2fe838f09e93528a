"""The live page's two 3D views and its camera (issue 18, items 2 and 4), in Debian's
headless Chromium: the view from above beside the seat's, swapped and enlarged by the
participant (and reported to the server); "Reset view"; viser's own panel never shown,
in the page's frames nor on a phone-sized screen.

One server, one session and one live page for the module (the views draw in software
here, and a page with its 3D views takes tens of seconds to start).
"""

import contextlib

import pytest

from tests.browser.conftest import DESKTOP, create_session, delete_session, remembered_view_step, state, wait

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


@contextlib.contextmanager
def live_page(browser, server):
    """A session and its live page at a desktop size, both views started. The page starts
    with its view lowered to the last step, as a tab whose earlier page had to lower it
    does: a page drawing in software here lowers it anyway, its view reloaded at the
    last step under a test (test_live_page.py tests the lowering itself)."""
    token = create_session(server, "banana")
    page = browser.new_page(viewport=DESKTOP)
    page.add_init_script(remembered_view_step("2"))
    page.goto(f"{server}/live/{token}")
    wait(lambda: page.text_content("#hud-connection") == "connected")
    assert page.evaluate("pointandgoLive.viewStep") == 2, "at the last step: its view is never reloaded"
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
