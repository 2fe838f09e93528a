"""An experimenter's walk in a real browser (Debian's Chromium through Playwright), on a
real server and database: log in, create a study from a preset (by keyboard), set its
time limit, add a participant, spectate their trials as they run (the participant's
page in a second browser, driven by a fake gamepad), replay the recorded trial, open
the results of a demo study (made by `pointandgo demo-study`) and download the export.

Every admin page is checked with axe-core (no violations). What is asserted are
effects and counts (the HUD's time moves on, the replay's clock follows its
controls, the zip holds the bundle's files), never rates: the machine has two shared
cores and draws WebGL in software.
"""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pandas as pd
import pytest
from axe_playwright_python.sync_playwright import Axe
from sqlmodel import Session

from server.background import running_server
from study.accounts.experimenters import create_experimenter
from study.protocol.presets import load_preset
from study.storage.database import make_engine, upgrade
from tests.browser.conftest import DESKTOP, FAKE_GAMEPAD, chromium, stand_in_views
from tests.databases import sqlite_url
from tests.waiting import until

pytestmark = pytest.mark.view3d  # one at a time, after the other tests (dev.py test)

NAME, PASSWORD = "alice", "a long enough test password"
TIME_LIMIT_S = 4.0
"""The practice and recorded trials of the walk's study end by timeout this long (simulated
time) after their start; the tutorial's free practice, which is spectated, has no limit."""
DEMO = ("--preset", "paper-translation-study", "--participants", "4", "--workers", "2")
"""The demo study: the smallest (one task, two systems; 26 trials, ~100 000 ticks, ~15 s in
one process), walked by two processes (the module's server starts only after it)."""
PICTURE_DEMO = ("--preset", "paper-user-study", "--participants", "6")
"""With --pictures: the paper's user study, whose results have the Likert radar plots."""
BUNDLE = {
    "participants.csv",
    "trials.csv",
    "tlx.csv",
    "likert.csv",
    "rankings.csv",
    "ticks.csv",
    "codebook.csv",
    "study.json",
    "README.txt",
}
"""The export's files (docs/export.md); the zip may hold more (for example spss.sps)."""
PICTURE_VIEWPORT = {"width": 1280, "height": 800}
"""The README's pictures' size; without --pictures the walk is at DESKTOP's, where the
spectated and replayed views, drawn in software, cost 40 % less."""
PICTURE_BYTES = 300_000
"""A README picture larger than this is saved with a 256-colour palette."""
LIVE_TIMEOUT_S = 150.0
"""A live session or a playback on a loaded machine: starting it, its first frames."""
PICTURE_SETTLE_MS = 20_000
"""With --pictures: time for the spectated view to receive and draw its scene before its photograph."""


def live_wait(condition):
    return until(condition, timeout_s=LIVE_TIMEOUT_S, poll_s=0.2)


@pytest.fixture(scope="module")
def pictures(request) -> Path | None:
    """The folder given by --pictures (dev.py pictures), if any."""
    folder = request.config.getoption("--pictures")
    return Path(folder) if folder else None


@pytest.fixture(scope="module")
def admin_server(tmp_path_factory, pictures):
    """A server on a new database with an experimenter's account and a demo study (made
    by `pointandgo demo-study`): its URL."""
    folder = tmp_path_factory.mktemp("admin-walk")
    url = sqlite_url(folder / "study.db")
    upgrade(url)
    engine = make_engine(url)
    with Session(engine) as session:
        create_experimenter(session, NAME, PASSWORD, actor="cli:test")
    engine.dispose()
    environment = {"POINTANDGO_DATABASE_URL": url}
    demo = subprocess.run(
        [sys.executable, "-m", "server.cli", "demo-study", *(PICTURE_DEMO if pictures else DEMO)],
        env={**os.environ, **environment},
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert demo.returncode == 0, demo.stdout + demo.stderr
    assert demo.stdout.startswith("demo study 1:"), demo.stdout
    # Only now: a server starting interrupts the trials it finds running (the demo's, made
    # as the real flow makes them, are running while they are stored).
    with running_server(log=folder / "server.log", environment=environment) as server:
        yield server


class Admin:
    """The experimenter's page, checked with axe on each page (and photographed, with --pictures)."""

    def __init__(self, page, picture, pictures: bool) -> None:
        self.page, self.picture, self.pictures = page, picture, pictures
        self.frames: dict[str, int] = {}
        page.on("websocket", self._count)

    def _count(self, socket) -> None:
        self.frames[socket.url] = 0

        def received(_payload) -> None:
            self.frames[socket.url] += 1

        socket.on("framereceived", received)

    def frames_received(self, path: str) -> int:
        """Messages received by the page's websockets whose address has ``path`` (its views')."""
        self.page.wait_for_timeout(50)  # Playwright's sync API hands on events only in its calls
        return sum(count for url, count in self.frames.items() if path in url)

    def arrive(self, title: str, shot: str | None = None, *, prefix: bool = False) -> None:
        """The page titled ``title`` (or starting with it) is on show; axe finds nothing;
        photographed as ``shot`` with --pictures."""
        page = self.page

        def there() -> bool:
            shown = page.title().removesuffix(" - pointandgo admin")
            return shown.startswith(title) if prefix else shown == title

        until(there, timeout_s=LIVE_TIMEOUT_S, poll_s=0.1)
        results = Axe().run(page)
        assert results.violations_count == 0, results.generate_report()
        if shot:
            self.shoot(shot)

    def shoot(self, name: str) -> None:
        """A screenshot for the README (with --pictures; else none)."""
        path = self.picture(self.page, f"admin-{name}.png")
        if path is not None:
            _compress(path)

    def flash(self) -> str:
        return self.page.locator(".flash").first.text_content().strip()


def _compress(path: Path) -> None:
    from PIL import Image

    if path.stat().st_size > PICTURE_BYTES:
        with Image.open(path) as image:
            image.convert("RGB").quantize(colors=256).save(path, optimize=True)


@pytest.mark.pictures
def test_an_experimenter_runs_a_study_in_a_browser(playwright, browser, admin_server, picture, pictures):
    viewport = PICTURE_VIEWPORT if pictures else DESKTOP
    context = browser.new_context(viewport=viewport, accept_downloads=True)
    context.grant_permissions(["clipboard-read", "clipboard-write"])
    page = context.new_page()
    admin = Admin(page, picture, pictures is not None)

    page.goto(f"{admin_server}/admin/")
    admin.arrive("Log in")
    page.get_by_label("Name").fill(NAME)
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_role("button", name="Log in").click()
    admin.arrive("Studies")

    page.get_by_role("link", name="New study").click()
    admin.arrive("New study")
    _new_study_by_keyboard(page)
    admin.arrive("Study 2: Walk")
    version = load_preset("paper-translation-study").version
    assert admin.flash().startswith(f"Study 2 created from paper-translation-study {version}, 1 ")
    page.get_by_label("Trial time limit [s]").fill(f"{TIME_LIMIT_S}")
    page.get_by_role("button", name="Save the settings").click()
    admin.arrive("Study 2: Walk")
    assert admin.flash() == "Settings saved."
    assert "do not open yet" in page.text_content("#no-contact")
    page.get_by_label("Contact").fill("Walk Lab, walk@lab.example (ethics approval WALK-1)")
    page.get_by_role("button", name="Save the contact").click()
    admin.arrive("Study 2: Walk")
    assert admin.flash().startswith("Contact saved")
    assert page.locator("#no-contact").count() == 0
    page.get_by_label("How many").fill("1")
    page.get_by_role("button", name="Add", exact=True).click()
    admin.arrive("Study 2: Walk", "study")
    assert admin.flash() == "Added 1: P02."
    assert page.get_by_role("link", name=re.compile("^P0[12]$")).count() == 2

    page.get_by_role("link", name="P01", exact=True).click()
    admin.arrive("P01 of study 2", "participant")
    link = page.locator("#participant-link").input_value()
    assert re.fullmatch(f"{re.escape(admin_server)}/p/[A-Za-z0-9_-]+", link), link
    page.get_by_role("button", name="Copy the link").click()
    assert until(lambda: page.evaluate("navigator.clipboard.readText()") == link, timeout_s=10.0)
    assert page.get_by_role("img", name="QR code of P01's link").first.is_visible()

    with chromium(playwright) as elsewhere:
        _spectate_the_participant(admin, elsewhere, link)

    replay = page.locator("tr", has_text="b1-trial-1").get_by_role("link", name="Replay")
    trial_id = int(re.fullmatch(r"/admin/trials/(\d+)/replay", replay.get_attribute("href")).group(1))
    replay.click()
    admin.arrive(f"Replay of trial {trial_id}")
    _replay(admin)

    _results_of_the_demo(admin, admin_server, pictures)
    _export(admin, admin_server)
    context.close()


def _new_study_by_keyboard(page) -> None:
    """The translation study's preset (the last) with arrow keys, a name, one participant."""
    page.get_by_role("heading", name="New study").click()
    page.keyboard.press("Tab")  # the checked preset's radio: the paper's user study
    assert page.evaluate("document.activeElement.value") == "paper-user-study"
    page.keyboard.press("ArrowUp")
    assert page.evaluate("document.activeElement.value") == "paper-translation-study"
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.id") == "name"
    page.keyboard.type("Walk")
    page.keyboard.press("Tab")
    page.keyboard.type("1")
    page.keyboard.press("Enter")


def _spectate_the_participant(admin: Admin, elsewhere, link: str) -> None:
    """The participant (another browser, the fake gamepad) tries the first system in its
    tutorial while the experimenter watches, then runs the practice trial and the first
    recorded one. The experimenter's view is the trial's own, drawn; the participant's
    page has stand-ins for its views (tests/browser/conftest.py: two views drawn in
    software at once starve both), which it takes for views that have drawn."""
    page = admin.page
    participant = elsewhere.new_context(viewport={"width": 960, "height": 600})
    participant.add_init_script(FAKE_GAMEPAD)
    stand_in_views(participant)
    theirs = participant.new_page()
    api = link.replace("/p/", "/api/p/")
    for key, body in (("welcome", {}), ("consent", {"consent": True}), ("about-you", {}), ("joystick", {})):
        assert theirs.request.post(f"{api}/steps/{key}", data=body).ok, key
    theirs.goto(link)
    until(lambda: theirs.title().startswith("Step 5 of 18"), timeout_s=30.0)

    page.goto(f"{link.split('/p/')[0]}/admin/studies/2/participants/P01/spectate")
    admin.arrive("Spectate P01")
    status = page.locator("#hud-status")
    until(lambda: status.text_content() == "No trial is running now.", timeout_s=30.0)

    theirs.get_by_role("button", name="Try it").click()  # free practice: no time limit
    live_wait(lambda: theirs.locator("#hud-connection").text_content() == "connected")
    theirs.evaluate("window.__pad.axes[1] = -1")  # the stick pushed forward
    # Nothing was watched: the trial that starts is shown at once.
    live_wait(lambda: re.fullmatch(r"Watching trial \d+ \(b1-tutorial\) as it runs\.", status.text_content()))
    live_wait(lambda: admin.frames_received("/admin/spectate/") > 0)  # the view is connected
    first = _hud_time_s(page)
    live_wait(lambda: _hud_time_s(page) > first + 0.5)
    assert page.locator("#hud-system").text_content() == "png"
    assert page.locator("#hud-label").text_content() == "System A"
    assert page.locator("#hud-page").text_content() == "connected, driving"
    if admin.pictures:
        page.wait_for_timeout(PICTURE_SETTLE_MS)
    admin.arrive("Spectate P01", "spectate")
    theirs.evaluate("window.__pad.axes[1] = 0")
    _press(theirs, "Continue")
    ended = page.locator("#last-ended")
    live_wait(lambda: re.match(r"Trial \d+ \(b1-tutorial\): abandoned", ended.text_content()))
    assert page.locator("#view").is_hidden(), "the view is unloaded once the trial has ended"

    page.get_by_role("link", name="Back to P01").click()  # not watching: the view is costly here
    admin.arrive("P01 of study 2")
    for step in (6, 7):  # the practice trial, the first recorded one
        until(lambda step=step: theirs.title().startswith(f"Step {step} of 18"), timeout_s=30.0)
        theirs.get_by_role("button", name="Start").click()
        theirs.locator("#trial-ended").wait_for(timeout=LIVE_TIMEOUT_S * 1000)
        _press(theirs, "Continue")
    participant.close()
    recorded = page.locator("tr", has_text="b1-trial-1")

    def stored() -> bool:
        page.reload()
        return recorded.count() == 1 and "timeout" in recorded.text_content()

    live_wait(stored)
    admin.arrive("P01 of study 2")


def _press(page, name: str) -> None:
    """Press the button ``name`` of a page with a 3D view. Not with Playwright's click: that
    waits for two animation frames in a row, which the view drawn in software holds up long."""
    page.get_by_role("button", name=name, exact=True).evaluate("(button) => button.click()")


def _hud_time_s(page) -> float:
    """The spectated trial's time [s], from the HUD's "4.3 s of 6.0 s" (0 if none yet)."""
    found = re.match(r"([0-9.]+) s", page.locator("#hud-time").text_content())
    return float(found.group(1)) if found else 0.0


def _replay(admin: Admin) -> None:
    """Play, pause, seek (the slider by keyboard, and to a time), speed: the clock and the
    logged input beside the view follow."""
    page = admin.page
    play = page.locator("#play")
    live_wait(lambda: play.is_enabled())
    clock = page.locator("#time")
    duration = clock.text_content().split(" / ")[1]  # "6.00 s"
    end = f"{duration.removesuffix(' s')} / {duration}"
    page.get_by_label("Speed").select_option("0.25")  # a quarter of real time: 16 s to play
    _press(page, "Play")
    live_wait(lambda: page.locator("#replay-status").text_content() == "Playing at 0.25\u00d7.")
    live_wait(lambda: _replay_time_s(page) > 0.1)
    _press(page, "Pause")
    live_wait(lambda: play.text_content() == "Play")
    held = _replay_time_s(page)
    assert clock.text_content() != end, "paused on the way"
    page.wait_for_timeout(600)
    assert _replay_time_s(page) == held, "paused, the playhead holds"
    page.locator("#seek").focus()
    page.keyboard.press("End")
    live_wait(lambda: clock.text_content() == end)
    page.keyboard.press("Home")
    live_wait(lambda: clock.text_content().startswith("0.00 / "))
    page.evaluate(
        """() => { const seek = document.getElementById("seek"); seek.value = 2;
                   seek.dispatchEvent(new Event("change", {bubbles: true})); }"""
    )
    live_wait(lambda: clock.text_content().startswith("2.00 / "))
    assert page.locator("#logged-mode").text_content() == "translation"
    assert "µm" in page.locator("#agreement").text_content()
    admin.shoot("replay")
    page.get_by_label("Speed").select_option("4")
    _press(page, "Play")
    live_wait(lambda: page.locator("#replay-status").text_content() == "Playing at 4\u00d7.")
    live_wait(lambda: play.text_content() == "Play")  # at the end it stops
    assert clock.text_content() == end


def _replay_time_s(page) -> float:
    return float(page.locator("#time").text_content().split(" / ")[0])


def _results_of_the_demo(admin: Admin, server: str, pictures: Path | None) -> None:
    page = admin.page
    page.goto(f"{server}/admin/")
    admin.arrive("Studies", "studies")
    preset = load_preset((PICTURE_DEMO if pictures else DEMO)[1])
    page.get_by_role("link", name=re.compile(f"^Demo: {preset.title}")).click()
    admin.arrive(f"Study 1: Demo: {preset.title}", prefix=True)
    page.get_by_role("link", name="Results").click()
    admin.arrive(f"Results of study 1: Demo: {preset.title}", "results", prefix=True)
    assert page.get_by_role("heading", name=re.compile("^Table II")).is_visible()
    figures = page.locator("main img")
    assert figures.count() >= 1
    for figure in figures.all():
        assert figure.evaluate("(e) => e.complete && e.naturalWidth > 0"), figure.get_attribute("src")
    if pictures is not None:
        likert = page.request.get(f"{server}/admin/studies/1/results/likert_radar.png")
        assert likert.headers["content-type"] == "image/png"
        (pictures / "admin-plot-likert.png").write_bytes(likert.body())


def _export(admin: Admin, server: str) -> None:
    """The walk's own study (2): the zip holds the bundle, which pandas reads."""
    page = admin.page
    page.goto(f"{server}/admin/studies/2")
    admin.arrive("Study 2: Walk")
    with page.expect_download(timeout=LIVE_TIMEOUT_S * 1000) as download:
        page.get_by_role("link", name="Download the export (zip)").click(no_wait_after=True)
    with zipfile.ZipFile(io.BytesIO(Path(download.value.path()).read_bytes())) as bundle:
        names = {name.removeprefix("study-2/") for name in bundle.namelist()}
        assert names >= BUNDLE, names
        trials = pd.read_csv(bundle.open("study-2/trials.csv"), keep_default_na=False, na_values=[""])
        codebook = pd.read_csv(bundle.open("study-2/codebook.csv"), keep_default_na=False, na_values=[""])
    ran = list(zip(trials["step_key"], trials["outcome"], strict=True))
    assert ran == [("b1-tutorial", "abandoned"), ("b1-practice-1", "timeout"), ("b1-trial-1", "timeout")]
    assert set(trials.columns) == set(codebook[codebook["file"] == "trials.csv"]["column"])
