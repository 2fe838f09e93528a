"""The spectate and replay pages' own scripts in Debian's Chromium, against what the server
sends them (found by an experimenter's walk in Chromium).

The pages are the app's own (rendered by the app, with its static files); the HUD the
spectate page polls is played from states the app really sent, in the order of a
participant's session; the 3D view is a stand-in page with viser's notice and an
animation loop (the real view's frames are measured in tests/browser). So these tests
need no viser, no trial running in real time, and no server of their own.
"""

import copy
import json
import time
from pathlib import Path

import pytest

from tests.server.test_playback_api import _recorded_trial_fast, _start
from tests.server.test_spectate import participant_at_trial, watched
from tests.waiting import until

sync_api = pytest.importorskip("playwright.sync_api")
axe_api = pytest.importorskip("axe_playwright_python.sync_playwright")
from tests.browser.conftest import CHROMIUM, CHROMIUM_ARGS  # noqa: E402 (needs Playwright)

ORIGIN = "http://pointandgo.test"
STATIC = Path(__file__).resolve().parents[2] / "web" / "static"
FAKE_VIEW = """<!doctype html><html lang="en"><head><title>3D view</title></head><body>
<div class="mantine-Notifications-root">Software WebGL rendering detected</div>
<script>
  window.framesDrawn = 0;
  (function draw() { window.framesDrawn += 1; requestAnimationFrame(draw); })();
</script></body></html>"""
"""What matters of viser's client here: its notice, and a view drawn frame after frame."""

WATCHING_CAP = {"maxFps": 20, "idleRatio": 1}
"""web/static/view-frames.js WATCHING: the participant's page's first step down."""

only_sqlite = pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
"""The pages' scripts do not depend on the database: one is enough."""


class FakeSite:
    """Answers the browser's requests to ORIGIN: the pages given, the static files, the
    HUD in force (set ``hud``), the stand-in view.

    A running trial's clock moves on at each poll of its HUD, as a live session's does:
    the page says a HUD that comes back the same is stale (after a second), and would
    say so over "Watching trial ..." on a machine slow to get through a check."""

    TICK_S = 0.1
    """The trial's time between two polls: the page polls at 10 Hz."""

    def __init__(self, pages: dict[str, str], json_answers: dict[str, tuple[int, dict]]) -> None:
        self.pages, self.json_answers = pages, json_answers
        self.hud: dict | None = None
        self._polls = 0

    def _hud_now(self) -> dict:
        hud = copy.deepcopy(self.hud)
        if hud and hud["trial"] and not hud["trial"]["state"].get("trial_over"):
            self._polls += 1
            hud["trial"]["state"]["t"] += self.TICK_S * self._polls
        return hud

    def handle(self, route) -> None:
        path = route.request.url.removeprefix(ORIGIN).split("?")[0]
        if path in self.pages:
            route.fulfill(status=200, content_type="text/html", body=self.pages[path])
        elif path.startswith("/static/") and (STATIC / path.removeprefix("/static/")).is_file():
            route.fulfill(status=200, path=str(STATIC / path.removeprefix("/static/")))
        elif path.startswith("/api/admin/spectate/") and self.hud is not None:
            route.fulfill(status=200, content_type="application/json", body=json.dumps(self._hud_now()))
        elif path in self.json_answers:
            code, body = self.json_answers[path]
            route.fulfill(status=code, content_type="application/json", body=json.dumps(body))
        elif path.endswith("/viewer/"):
            route.fulfill(status=200, content_type="text/html", body=FAKE_VIEW)
        else:
            route.fulfill(status=404, content_type="application/json", body='{"detail": "not here"}')


def _browse(site: FakeSite, url: str, check):
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            errors: list[str] = []
            page.on("pageerror", lambda error: errors.append(str(error)))
            page.route(f"{ORIGIN}/**", site.handle)
            page.goto(ORIGIN + url)
            check(page)
            assert errors == [], "the page's scripts ran without an error"
        finally:
            browser.close()


def _wait(condition, timeout_s: float = 30.0):
    """A loaded machine's headless Chromium: wait long, poll gently."""
    return until(condition, timeout_s=timeout_s, poll_s=0.1)


def _view_state(page) -> dict:
    """The stand-in view's notice (shown or not), frame cap and frames drawn so far."""
    return page.evaluate(
        """() => {
          const frame = document.getElementById("view").contentWindow;
          const notice = frame.document.querySelector(".mantine-Notifications-root");
          return {
            notice: notice ? frame.getComputedStyle(notice).display : null,
            cap: frame.pointandgoFrameCap || null,
            frames: frame.framesDrawn || 0,
          };
        }"""
    )


def _watched_view_is_lightened(page) -> None:
    """viser's notice hidden, the view's frames capped as WATCHING."""
    state = _wait(lambda: (s := _view_state(page))["cap"] is not None and s)
    assert state["notice"] == "none", "viser's own notice is hidden"
    assert state["cap"] == WATCHING_CAP
    first, started = _view_state(page)["frames"], time.monotonic()
    time.sleep(2.0)
    drawn, elapsed = _view_state(page)["frames"] - first, time.monotonic() - started
    assert drawn <= WATCHING_CAP["maxFps"] * elapsed + 2, "at most maxFps frames a second"


def _no_axe_violations(page) -> None:
    result = axe_api.Axe().run(page)
    assert result.violations_count == 0, result.generate_report()


def _huds(admin_client, engine) -> tuple[str, dict, dict, dict]:
    """The spectate page's URL and three HUD states the app really sent for a participant:
    before any trial, while one runs, and after it ended."""
    study_id, participant_id, code, token = participant_at_trial(engine)
    hud_url = f"/api/admin/spectate/{watched(admin_client, participant_id)}"
    idle = admin_client.get(hud_url).json()
    session = admin_client.app.state.trials.start(token, "b1-trial-1")
    session.view_shown(time.monotonic())  # as its page does once the view has drawn: the clock starts
    running = _wait(lambda: (h := admin_client.get(hud_url).json())["trial"] and h)
    ended = _wait(lambda: (h := admin_client.get(hud_url).json())["last_ended"] and not h["trial"] and h)
    return f"/admin/studies/{study_id}/participants/{code}/spectate", idle, running, ended


def _another(running: dict, step: int) -> dict:
    """The participant's trial ``step`` later than ``running``'s, running."""
    hud = copy.deepcopy(running)
    hud["trial"]["id"] += step
    hud["trial"]["step_key"] = f"b1-trial-{1 + step}"
    hud["trial"]["state"]["t"] = 0.1
    return hud


def _shown(page, selector: str) -> bool:
    return page.is_visible(selector)


@only_sqlite
def test_the_spectate_page_loads_a_trial_that_starts_while_nothing_is_watched(admin_client, engine):
    """a page opened to watch shows the trial that starts; "Watch the next
    trial" only when loading it would replace the view of another."""
    url, idle, running, ended = _huds(admin_client, engine)
    site = FakeSite({url: admin_client.get(url).text}, {})
    first = running["trial"]["id"]
    second, third = _another(running, 1), _another(running, 2)
    after_second = copy.deepcopy(ended) | {"last_ended": ended["last_ended"] | {"id": first + 1}}

    def check(page) -> None:
        site.hud = idle
        _wait(lambda: "No trial is running now." in page.text_content("#hud-status"))
        assert not _shown(page, "#view")
        site.hud = running  # the participant's first trial starts
        _wait(lambda: _shown(page, "#view"))
        assert not _shown(page, "#watch-next"), "nothing to offer: it is watched"
        assert f"Watching trial {first}" in page.text_content("#hud-status")
        _watched_view_is_lightened(page)
        _no_axe_violations(page)
        site.hud = second  # the next one started before a poll saw the first end
        _wait(lambda: _shown(page, "#watch-next"))
        assert not _shown(page, "#view"), "the view of the trial that ended is closed"
        assert "b1-trial-2" in page.text_content("#watch-next")
        _no_axe_violations(page)
        page.click("#watch-next")
        _wait(lambda: _shown(page, "#view") and not _shown(page, "#watch-next"))
        _wait(lambda: f"Watching trial {first + 1}" in page.text_content("#hud-status"))  # next poll
        site.hud = after_second  # it ends: nothing is watched
        _wait(lambda: not _shown(page, "#view"))
        site.hud = third  # and the next starts: shown at once
        _wait(lambda: _shown(page, "#view"))
        assert not _shown(page, "#watch-next")
        assert f"Watching trial {first + 2}" in page.text_content("#hud-status")

    _browse(site, url, check)


@only_sqlite
def test_the_replay_pages_view_is_lightened_as_the_participants_is(admin_client, engine):
    """On the replay page: its playback's view, notice hidden, frames capped."""
    trial_id = _recorded_trial_fast(engine)
    url = f"/admin/trials/{trial_id}/replay"
    playback = _start(admin_client, trial_id).json()
    state = _wait(lambda: (s := admin_client.get(playback["state_url"]).json())["finished"] and s)
    started = playback | {"viewer_url": f"/admin/playbacks/{playback['token']}/viewer/", "state": state}
    site = FakeSite(
        {url: admin_client.get(url).text},
        {f"/api/admin/trials/{trial_id}/playback": (201, started), playback["state_url"]: (200, state)},
    )

    def check(page) -> None:
        _wait(lambda: "Paused." in page.text_content("#replay-status"))
        _watched_view_is_lightened(page)
        _no_axe_violations(page)

    _browse(site, url, check)
