"""The HUD when no state comes and at a trial's end, and the pages on a phone, in a real
browser (Debian's Chromium through Playwright), without a server.

Each page is the app's own template, rendered by the app's own Jinja environment and
served with the app's static files through Playwright's routing, at a made-up
origin; the input socket is Playwright's (route_web_socket), which sends HUD states of
the server's shape (input_socket.HUD_FIELDS) when the test says, or none, and closes as
the server closes a trial that has ended. The 3D view is a blank page: these are
layout and HUD checks, and a page with the view drawn in software is slow here. The
same HUD at the end of a real trial is checked in test_participant_walk.py.
"""

from __future__ import annotations

import itertools
import json
import mimetypes
import time
from urllib.parse import urlparse

import pytest

from server.webapp.control_keys import control_keys
from server.webapp.routes import participant_pages
from server.webapp.routes.input_socket import CLOSE_TRIAL_OVER, HUD_FIELDS
from server.webapp.routes.pages import JOYSTICK_PRESETS
from server.webapp.security.templates import admin_templates
from study.protocol.questionnaires import TLX_MARKS, TLX_SUBSCALES
from tests.browser.conftest import COUNT_REWRITES, FAKE_GAMEPAD
from web import STATIC_DIR

ORIGIN = "http://pointandgo.test"
TOKEN, KEY = "participant-token", "b1-trial-1"
API = f"/api/p/{TOKEN}"
PHONE = {"width": 390, "height": 844}
ZOOMED = {"width": 640, "height": 360}
"""1280 x 720 at 200 % zoom, in CSS pixels."""
ZOOMED_WIDE = {"width": 960, "height": 540}
"""1920 x 1080 at 200 % zoom: wide enough for the HUD beside the view."""
WIDE = {"width": 1280, "height": 720}
TIME_LIMIT_S = 8.0
TIMEOUT_WORDS = "Time is up: this run has ended."
"""What the server's close says when a trial has timed out (server/trials/runner.py)."""
HUD_PERIOD_MS = 100
"""The server sends the HUD ten times a second."""
SAID_WITHIN_S = 4.0
"""The issue: a HUD without news says so "within a few seconds"."""
MIN_TARGET_PX = 44


def _page_context(kind: str, **more: object) -> dict[str, object]:
    """What participant_pages.participant_page gives every step's template."""
    return {
        "heading": f"Step 7 of 14: System A, {kind}",
        "number": 7,
        "total": 14,
        "key": KEY,
        "kind": kind,
        "api": API,
        "label": "System A",
        "task": "banana",
        "instruction": "Pick up the banana from the plate and put it in the bowl.",
        "labels": ["System A", "System B"],
        **more,
    }


def _render(template: str, context: dict[str, object]) -> str:
    return participant_pages.templates.env.get_template(template).render(context)


SPECTATE_HUD = "/api/admin/spectate/1"


def _live_context(kind: str, scene: str, hud_heading: str, **more: object) -> dict[str, object]:
    """A step's page with its run going on (participant_pages._live's fields)."""
    return _page_context(
        kind,
        live=True,
        token="session-token",
        scene=scene,
        system="System A",
        input_url="/ws/sessions/session-token/input",
        viewer_url="/viewer/session-token/",
        hud_heading=hud_heading,
        modes=["translation", "rotation"],
        twist=True,
        mapping=None,
        **more,
    )


PAGES = {
    "/trial": _render(
        "participant/trial.html", _live_context("trial", "banana", "Step 7 of 14: System A, trial 1 of 1")
    ),
    "/tutorial": _render(
        "participant/tutorial.html",
        _live_context(
            "tutorial",
            "practice",
            "System A: practice",
            mode_count=2,
            controls=control_keys(None),
            mode_keys=participant_pages.MODE_KEYS,
            guide={},
            headings={},
            picture_caption="",
            cues_caption=participant_pages.CUES_CAPTION,
            picture_url="/tutorial.png",
            interrupted=False,
        ),
    ),
    "/tlx": _render(
        "participant/ratings.html",
        _page_context("tlx", items=TLX_SUBSCALES, marks=list(TLX_MARKS), intro="choose a mark."),
    ),
    "/joystick": _render(
        "participant/joystick.html",
        _page_context("joystick", layout="participant/base.html", presets=JOYSTICK_PRESETS),
    ),
    "/spectate": admin_templates.env.get_template("admin/spectate.html").render(
        experimenter="alice",
        csrf_token="token",
        study={"name": "Walk"},
        participant={"code": "P01"},
        hud_url=SPECTATE_HUD,
        viewer_url="/viewer/spectated/",
        participant_url="/admin/studies/1/participants/P01",
    ),
}


class Spectated:
    """What the spectate page's poll gets (server/webapp/routes/admin/live.py's shape):
    a running trial whose time moves on, or the same state again."""

    def __init__(self) -> None:
        self.answer = "fresh"  # or "same"
        self.t = 0.0

    def __call__(self, route) -> None:
        if self.answer == "fresh":
            self.t += HUD_PERIOD_MS / 1000
        trial = {"id": 7, "step_key": KEY, "block": 1, "kind": "recorded", "index": 1, "attempt": 1}
        trial |= {"task": "banana", "system": "png", "seed": 1, "label": "System A", "page_connected": True}
        state = {key: value for key, value in _hud(round(self.t, 3)).items() if key != "type"}
        trial["state"] = state
        route.fulfill(json={"participant": {}, "live": True, "trial": trial, "last_ended": None})


def _serve(route) -> None:
    """The pages above, the app's static files, a blank 3D view, and the participant's
    API as a running trial's page polls it."""
    path = urlparse(route.request.url).path
    if path in PAGES:
        route.fulfill(body=PAGES[path], content_type="text/html")
    elif path.startswith("/static/") and (file := STATIC_DIR / path.removeprefix("/static/")).is_file():
        route.fulfill(body=file.read_bytes(), content_type=mimetypes.guess_type(file.name)[0])
    elif path.startswith("/viewer/"):
        route.fulfill(body="<!doctype html><title>3D view</title>", content_type="text/html")
    elif path == f"{API}/trial":
        route.fulfill(json={"step": KEY, "outcome": "running"})
    elif path == API:
        route.fulfill(json={"step": {"key": KEY}, "trial": {"outcome": "running"}})
    else:
        route.fulfill(status=404, body="not here")


class Sockets:
    """The page's input sockets, as Playwright routes them: nothing reaches a server."""

    def __init__(self) -> None:
        self.opened: list = []
        self.sent: list[dict] = []
        """What the page sent on them."""

    def __call__(self, socket) -> None:
        self.opened.append(socket)
        socket.on_message(lambda message: self.sent.append(json.loads(message)))

    @property
    def latest(self):
        return self.opened[-1]


@pytest.fixture(scope="module")
def page(browser):
    page = browser.new_page(viewport=WIDE)
    page.route(f"{ORIGIN}/**", _serve)
    yield page
    page.close()


def _open(page, path: str, viewport: dict[str, int] = WIDE) -> Sockets:
    page.set_viewport_size(viewport)
    sockets = Sockets()
    page.route_web_socket(f"{ORIGIN.replace('http', 'ws')}/ws/**", sockets)
    page.goto(f"{ORIGIN}{path}")
    page.wait_for_function("document.getElementById('hud-connection').textContent === 'connected'")
    return sockets


def _hud(t: float, **changes: object) -> dict[str, object]:
    """A HUD message with the server's fields, of a trial of the banana task."""
    message = {
        "type": "hud",
        "t": t,
        "system": "System A",
        "mode": "translation",
        "mode_switches": 0,
        "success": False,
        "input_stale": False,
        "real_time_factor": 1.0,
        "gripper": 0.0,
        "gripper_command": 0.0,
        "progress": {"banana_to_bowl_m": 0.3, "banana_in_bowl": False},
        "trial": 1,
        "instruction": "Pick up the banana from the plate and put it in the bowl.",
        "started": True,
        "trial_over": False,
        "outcome": None,
        "time_limit_s": TIME_LIMIT_S,
        "waits_for_neutral": False,
        "held_back_by": None,
    } | changes
    assert set(message) - {"type"} == set(HUD_FIELDS), "the server's HUD message"
    return message


def _send(page, socket, *messages: dict[str, object]) -> None:
    """Each message in turn, as the server sends them (HUD_PERIOD_MS apart)."""
    for message in messages:
        socket.send(json.dumps(message))
        page.wait_for_timeout(HUD_PERIOD_MS)


def _text(page, element_id: str) -> str:
    return page.locator(f"#{element_id}").text_content()


def _until(page, condition, socket, sending=None, within_s: float = SAID_WITHIN_S) -> None:
    """Wait for ``condition()`` (within_s at most), sending the HUD message
    ``sending()`` on ``socket`` every HUD period meanwhile if given (else nothing comes)."""
    for _ in range(int(within_s * 1000 / HUD_PERIOD_MS)):
        if condition():
            return
        if sending is not None:
            _send(page, socket, sending())
        else:
            page.wait_for_timeout(HUD_PERIOD_MS)
    raise AssertionError(f"not within {within_s} s: {page.locator('#hud').inner_text()}")


def test_the_spectator_sees_when_nothing_new_comes_and_when_it_comes_again(page):
    spectated = Spectated()
    page.route(f"{ORIGIN}{SPECTATE_HUD}", spectated)
    page.goto(f"{ORIGIN}/spectate")
    status, their_page = page.locator("#hud-status"), page.locator("#hud-page")
    stick = page.locator("#hud-input")
    page.wait_for_function("document.getElementById('hud-page').textContent === 'connected, driving'")
    spectated.answer = "same"  # the session does not answer: the server has its last state
    status.filter(has_text="Nothing new has come since").wait_for(timeout=SAID_WITHIN_S * 1000)
    assert "connected" not in their_page.text_content()
    assert stick.text_content().startswith("not known")
    spectated.answer = "fresh"
    page.wait_for_function("document.getElementById('hud-page').textContent === 'connected, driving'")
    assert status.text_content().startswith("Watching trial 7")
    page.unroute(f"{ORIGIN}{SPECTATE_HUD}")


def test_the_spectators_hud_is_written_only_where_it_changes(page):
    """Ten polls a second of a trial whose time moves on: the time is written, and no
    field again with the text it has (each write has the browser paint the page anew)."""
    page.add_init_script(COUNT_REWRITES)
    page.route(f"{ORIGIN}{SPECTATE_HUD}", Spectated())
    page.goto(f"{ORIGIN}/spectate")
    page.wait_for_function("document.getElementById('hud-page').textContent === 'connected, driving'")
    start = page.evaluate("window.__writes")
    page.wait_for_timeout(1500)
    assert page.evaluate("window.__writes") - start >= 5, "the time moved on"
    assert page.evaluate("window.__rewrites") == []
    page.unroute(f"{ORIGIN}{SPECTATE_HUD}")


def test_a_spectator_whose_trials_server_is_gone_is_taken_to_the_trial_again(page):
    """The proxy answers 502 when the instance that the page's addresses name does not
    answer (it was stopped): the page loads again, which names the instance that runs
    the trial now, at most once in 5 s while that goes on (the server's trial ended
    meanwhile: docs/deployment.md)."""
    spectated = Spectated()
    loads: list[float] = []
    page.on("request", lambda r: r.url == f"{ORIGIN}/spectate" and loads.append(time.monotonic()))
    page.route(f"{ORIGIN}{SPECTATE_HUD}", spectated)
    page.goto(f"{ORIGIN}/spectate")
    page.evaluate("sessionStorage.clear()")
    page.wait_for_function("document.getElementById('hud-page').textContent === 'connected, driving'")
    page.unroute(f"{ORIGIN}{SPECTATE_HUD}")
    page.route(f"{ORIGIN}{SPECTATE_HUD}", lambda route: route.fulfill(status=502, body="Bad Gateway"))
    _until(page, lambda: len(loads) >= 2, None)
    page.wait_for_function("document.getElementById('hud-page') !== null")
    # loaded again, and the server still gone: said, and not loaded again for a while
    page.locator("#hud-status").filter(has_text="The server answered 502").wait_for(
        timeout=SAID_WITHIN_S * 1000
    )
    page.wait_for_timeout(3000)
    assert len(loads) == 2, "not loaded again within 5 s"
    _until(page, lambda: len(loads) >= 3, None)
    assert loads[2] - loads[1] >= 4.9
    page.unroute(f"{ORIGIN}{SPECTATE_HUD}")


def test_a_practice_that_is_cut_off_brings_the_tutorials_page_back(page):
    """A tutorial's free practice that the participant API no longer has running (cut
    off: its server stopped) loads the step's page again, which says so and offers Try
    it (tests/server/test_participant_api.py); while it runs, the page stays."""
    loads: list[str] = []
    page.on("request", lambda r: r.url == f"{ORIGIN}/tutorial" and loads.append(r.url))
    running = {"now": True}

    def trial(route) -> None:
        if running["now"]:
            route.fulfill(json={"step": KEY, "kind": "free", "live": True})
        else:
            route.fulfill(status=404, json={"detail": "No trial of yours is running."})

    page.route(f"{ORIGIN}{API}/trial", trial)
    sockets = _open(page, "/tutorial")
    _send(page, sockets.latest, *(_hud(t / 10) for t in range(5)))
    page.wait_for_timeout(2500)  # two polls of the API, at least
    assert len(loads) == 1, "a running practice's page stays"
    # Cut off: the step's page again (the server would render it without the practice).
    page.route(f"{ORIGIN}/tutorial", lambda route: route.fulfill(body="<title>tutorial</title>"))
    running["now"] = False
    _until(page, lambda: len(loads) == 2, None)
    page.wait_for_function("document.title === 'tutorial'")  # loaded, not only asked for
    page.unroute(f"{ORIGIN}/tutorial")
    page.unroute(f"{ORIGIN}{API}/trial")


def _is_said_frozen(page) -> bool:
    return "connected" not in _text(page, "hud-connection") and page.is_visible("#hud-notice")


def test_a_hud_that_hears_nothing_new_says_so_and_takes_it_back(page):
    socket = _open(page, "/trial").latest
    clock = iter(range(10_000))
    fresh = lambda: _hud(next(clock) * HUD_PERIOD_MS / 1000)  # noqa: E731
    _send(page, socket, *(fresh() for _ in range(5)))
    assert _text(page, "hud-connection") == "connected"
    assert _text(page, "hud-robot") == "following the input"

    # The same state again and again (the session's process does not answer: the
    # server relays its last state), then none at all (the socket delivers nothing).
    for stalled in (_hud(0.5), None):
        _until(page, lambda: _is_said_frozen(page), socket, stalled and (lambda s=stalled: s))
        assert "following the input" not in _text(page, "hud-robot")
        assert "Nothing new has come from the robot" in _text(page, "hud-notice")
        assert "Nothing new from the robot" in _text(page, "hud-glance")
        _until(page, lambda: _text(page, "hud-connection") == "connected", socket, fresh)
        assert _text(page, "hud-robot") == "following the input"
        assert page.is_hidden("#hud-notice")
        assert _text(page, "hud-announce") == "The robot answers again."


def test_after_a_switch_the_hud_says_the_new_mode_waits_for_the_stick_to_be_let_go(page):
    """A stick still tilted through a mode switch does nothing in the new mode until it
    is let go (docs/control.md): the robot line tells the participant so, then follows again."""
    socket = _open(page, "/trial").latest
    _send(page, socket, _hud(0.1, mode="rotation", mode_switches=1, waits_for_neutral=True))
    assert _text(page, "hud-robot") == "waiting: let go of the stick to move in the new mode"
    _send(page, socket, _hud(0.2, mode="rotation", mode_switches=1))
    assert _text(page, "hud-robot") == "following the input"


def test_an_arm_held_back_by_what_it_presses_on_is_said(page):
    """A participant far away cannot feel the arm press on the table: the robot line
    says what holds it back, and goes back to following once it moves again."""
    socket = _open(page, "/trial").latest
    _send(page, socket, _hud(0.1, held_back_by="the table"))
    assert _text(page, "hud-robot") == "held back: pressing on the table"
    _send(page, socket, _hud(0.2))
    assert _text(page, "hud-robot") == "following the input"
    # No input reaching the robot says more: what the stick does, nothing.
    _send(page, socket, _hud(0.3, held_back_by="the table", input_stale=True))
    assert _text(page, "hud-robot") == "stopped: no input is reaching it"


def test_a_gamepad_gone_while_nothing_new_comes_is_said_beside_it(page):
    """Two notices at once, a line each; each goes when what raised it ends, the other
    staying (the CI run where a later notice overwrote "no longer seen")."""
    socket = _open(page, "/trial").latest
    clock = iter(range(10_000))
    fresh = lambda: _hud(next(clock) * HUD_PERIOD_MS / 1000)  # noqa: E731
    page.evaluate(FAKE_GAMEPAD)  # polled at every frame: seen from now on
    _until(page, lambda: _text(page, "hud-input") == "fake flight stick", socket, fresh)
    page.evaluate("Navigator.prototype.getGamepads = () => []")
    _until(page, lambda: "no longer seen" in _text(page, "hud-notice"), socket, fresh)
    _until(page, lambda: _is_said_frozen(page), socket)  # then nothing comes

    lines = page.locator("#hud-notice .notice-line")
    said = lines.all_text_contents()
    assert len(said) == 2, said
    assert said[0].startswith("Nothing new has come from the robot")
    assert said[1].startswith("Your joystick or gamepad is no longer seen")
    _until(page, lambda: _text(page, "hud-connection") == "connected", socket, fresh)
    assert lines.all_text_contents() == [said[1]], "the robot answers: the gamepad is still gone"
    page.evaluate(FAKE_GAMEPAD)
    _until(page, lambda: page.is_hidden("#hud-notice"), socket, fresh)
    assert _text(page, "hud-announce") == "Your joystick or gamepad is back."


def test_a_trial_waiting_for_its_view_says_so_and_the_page_sends_no_input(page):
    """The stand-in view never draws (no canvas): the trial's clock has not started, the
    HUD says why, and the page keeps its input (server/live/loop.py)."""
    sockets = _open(page, "/trial")
    _send(page, sockets.latest, _hud(0.0, started=False))
    page.keyboard.down("i")  # the default key of a forward tilt (web/static/input.js)
    page.wait_for_timeout(500)
    page.keyboard.up("i")
    assert _text(page, "hud-robot") == "waiting: the trial starts when the 3D view is shown"
    assert _text(page, "hud-time") == "0:00 of 0:08"
    sent = _kinds_sent(sockets)
    assert "input" not in sent, "no input before the view is shown"
    assert "view_shown" not in sent, "a view that has not drawn is not reported shown"

    # A canvas of one colour (viser's before the scene comes): still not shown.
    body = page.frame_locator("#view").locator("body")
    body.evaluate(BLANK_CANVAS)
    page.wait_for_timeout(1000)
    assert "view_shown" not in _kinds_sent(sockets), "a canvas without the scene is not the scene shown"
    # Once the view draws a scene (a picture that stays), the page says so and the same key drives.
    body.evaluate(SCENE_DRAWN)
    _until(page, lambda: "view_shown" in _kinds_sent(sockets), sockets.latest)
    page.keyboard.down("i")
    _until(page, lambda: "input" in _kinds_sent(sockets), sockets.latest)
    page.keyboard.up("i")


BLANK_CANVAS = """body => {
  const canvas = Object.assign(document.createElement("canvas"), { width: 640, height: 480 });
  const context = canvas.getContext("2d");
  context.fillStyle = "#f0f0f0";
  context.fillRect(0, 0, 640, 480);
  body.append(canvas);
}"""
SCENE_DRAWN = """body => {
  const context = body.querySelector("canvas").getContext("2d");
  context.fillStyle = "#806040";  // a table
  context.fillRect(100, 300, 440, 120);
  context.fillStyle = "#303030";  // an arm
  context.fillRect(300, 80, 40, 220);
}"""
"""What the stand-in view draws: a picture of one colour, then one of a scene."""


def _kinds_sent(sockets) -> set[str]:
    """The types of the messages the page has sent on its input socket."""
    return {message["type"] for message in sockets.sent}


@pytest.mark.parametrize("last_state_says_it", [False, True])
def test_at_a_trials_end_the_hud_says_it_ended(page, last_state_says_it):
    """The trial times out at 0:08. The server's close says so; the state that says it
    (trial_over) may or may not come before it. Either way the HUD no more says
    "following the input", nor "0:07 of 0:08" beside "Time is up"."""
    sockets = _open(page, "/trial")
    _send(page, sockets.latest, *(_hud(t) for t in (7.5, 7.7, 7.9, 7.97)))
    assert _text(page, "hud-time") == "0:07 of 0:08"
    if last_state_says_it:  # its time runs on: the arm is held after the end
        _send(
            page,
            sockets.latest,
            _hud(8.0, trial_over=True, outcome="timeout"),
            _hud(8.1, trial_over=True, outcome="timeout"),
        )
    sockets.latest.close(code=CLOSE_TRIAL_OVER, reason=TIMEOUT_WORDS)
    page.locator("#trial-ended").wait_for()
    assert page.text_content("#trial-ended-text") == TIMEOUT_WORDS
    robot, time = _text(page, "hud-robot"), _text(page, "hud-time")
    assert "following the input" not in robot
    assert robot.endswith("this run has ended")
    assert "0:07" not in time
    if last_state_says_it:
        assert time == "time is up: 0:08 of 0:08"
    else:
        assert time == "the run has ended"
    assert _text(page, "hud-connection") == "ended"
    if not last_state_says_it:  # and no "nothing new" after the end (said within 1.5 s)
        page.wait_for_timeout(1600)
        assert page.is_hidden("#hud-notice")


def _box(page, selector: str) -> dict[str, float]:
    box = page.locator(selector).bounding_box()
    assert box is not None, f"{selector} is not shown"
    return box


def _boxes(locator) -> list[dict[str, float]]:
    """The boxes of all the locator's elements in one call (relative to the viewport, as
    bounding_box gives them), each with its aria-label as ``name``, for the messages."""
    return locator.evaluate_all(
        """els => els.map((e) => {
          const r = e.getBoundingClientRect();
          return {x: r.x, y: r.y, width: r.width, height: r.height, name: e.getAttribute("aria-label")};
        })"""
    )


def _inside(inner: dict[str, float], outer: dict[str, float]) -> bool:
    return (
        inner["x"] >= outer["x"] - 0.5
        and inner["y"] >= outer["y"] - 0.5
        and inner["x"] + inner["width"] <= outer["x"] + outer["width"] + 0.5
        and inner["y"] + inner["height"] <= outer["y"] + outer["height"] + 0.5
    )


def _screen(viewport: dict[str, int]) -> dict[str, float]:
    return {"x": 0, "y": 0, "width": viewport["width"], "height": viewport["height"]}


def _no_sideways_scroll(page) -> None:
    overflow = page.evaluate("document.documentElement.scrollWidth - document.documentElement.clientWidth")
    assert overflow <= 0, f"the page scrolls sideways by {overflow} px"


def test_time_mode_and_gripper_stay_in_sight_beside_or_over_the_view(page):
    """On a phone and at 200 % zoom of 1280 x 720 the HUD is under the view: its time,
    mode and gripper stand over the view; at 200 % of 1920 x 1080 the HUD is beside it."""
    sockets = _open(page, "/trial", PHONE)
    for viewport in (PHONE, ZOOMED):
        page.set_viewport_size(viewport)
        _send(page, sockets.latest, _hud(41.2, mode="rotation", gripper=1.0, gripper_command=1.0))
        view = _box(page, "#view")
        assert view["y"] < viewport["height"] / 4, "the view first, under the header"
        glance = _box(page, "#hud-glance")
        assert _inside(glance, _screen(viewport)), "in sight without scrolling"
        assert _inside(glance, view), "over the 3D view"
        said = _text(page, "hud-glance")
        for row in ("hud-time", "hud-mode", "hud-gripper"):
            assert _text(page, row) in said, row
        assert "0:08 of 0:08" in said, "the limit caps the clock"
        _no_sideways_scroll(page)
    page.set_viewport_size(ZOOMED_WIDE)
    view = _box(page, "#view")
    assert page.is_hidden("#hud-glance"), "the HUD itself is in sight"
    for row in _boxes(page.locator("#hud-time, #hud-mode, #hud-gripper")):
        assert _inside(row, _screen(ZOOMED_WIDE))
        assert row["x"] >= view["x"] + view["width"], "beside the view"


def test_on_a_phone_each_tlx_scale_is_one_column_from_very_low_to_very_high(page):
    page.set_viewport_size(PHONE)
    page.goto(f"{ORIGIN}/tlx")
    _no_sideways_scroll(page)
    for subscale in TLX_SUBSCALES:
        group = page.locator(f"fieldset[data-field={subscale.key}]")
        marks = _boxes(group.locator(".mark"))
        assert len(marks) == len(TLX_MARKS) == 21
        assert len({round(box["x"]) for box in marks}) == 1, "one column"
        assert all(a["y"] + a["height"] <= b["y"] for a, b in itertools.pairwise(marks)), "0 down to 100"
        assert min(min(box["width"], box["height"]) for box in marks) >= MIN_TARGET_PX
        ends = group.locator(".mark").evaluate_all("els => [els[0].innerText, els.at(-1).innerText]")
        assert ends[0].split() == ["0", *subscale.low.split()]
        assert ends[1].split() == ["100", *subscale.high.split()]
        assert group.locator(".endpoints").is_hidden(), "said once, at the ends"
    page.set_viewport_size(WIDE)  # one row where it fits, the ends under it
    marks = _boxes(page.locator("fieldset[data-field=mental] .mark"))
    assert len({round(box["y"]) for box in marks}) == 1, "one row"
    assert page.locator("fieldset[data-field=mental] .endpoints").is_visible()


def test_on_a_phone_the_joystick_pages_add_and_clear_fit(page):
    page.set_viewport_size(PHONE)
    page.goto(f"{ORIGIN}/joystick")
    _no_sideways_scroll(page)
    buttons = _boxes(page.locator("#mapping .binding button"))
    assert len(buttons) == 18, "Add and Clear for each of the nine controls"
    for box in buttons:
        assert box["x"] >= 0, box["name"]
        assert box["x"] + box["width"] <= PHONE["width"], box["name"]
        assert min(box["width"], box["height"]) >= MIN_TARGET_PX, box["name"]
