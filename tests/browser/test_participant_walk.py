"""One participant's whole walk in a real browser (Debian's Chromium through
Playwright), on a real server and database: a shortened study of one task, two
systems and one recorded trial each, with a fake gamepad and the keyboard.

Every page of the walk is checked with axe-core (no violations), by its title and
heading ("Step 4 of 14: ..."), for blinding (no real system name in the page or
the messages it receives), and photographed with --pictures; one questionnaire is
answered by keyboard alone. Then every answer, trial and tick batch is looked for in
the database. Each trial ends by its time limit (TIME_LIMIT_S here), with the stick pushed.

The 3D views are stood in for by a canvas the live page takes for a drawn view
(conftest.py STAND_IN_VIEW), so the walk runs beside the other tests: what it checks is
the pages' own. The real view in a study's trial is the admin walk's (its participant's
page, spectated) and test_live_page.py's; with --pictures (dev.py pictures) the walk has
the real views, for the README's screenshots.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from axe_playwright_python.sync_playwright import Axe
from pydantic import ValidationError
from sqlmodel import Session, col, select

from controllers import SYSTEM_NAMES
from server.background import running_server
from server.webapp.routes.participant_api import InputMapping
from study.participants.enrolment import create_study
from study.protocol.presets import load_preset_file
from study.protocol.questionnaires import LIKERT_ITEMS, TLX_SUBSCALES
from study.storage.database import make_engine, upgrade
from study.storage.tables import Participant, Ranking, Response, TickBatch, Trial, TrialEvent
from tests.browser.conftest import FAKE_GAMEPAD, chromium, stand_in_views, wait
from tests.databases import sqlite_url
from tests.lab import LAB_CONTACT
from tests.server.test_participant_api import SHORT_PRESET
from tests.waiting import until

pytestmark = pytest.mark.long  # over 20 s of a worker's time: scheduled first (tests/conftest.py)

TIME_LIMIT_S = 15.0
"""Each trial ends by timeout this long (simulated time) after its start: long enough for
a page starved by its software-drawn view (a few sends a second, on a loaded machine) to
get its presses through before the end."""
LIMIT_WORDS = f"0:{TIME_LIMIT_S:02.0f}"
"""The limit as the HUD says it."""
STEPS = 14
REAL_NAMES = re.compile(
    r"(?<![.\w])(png|png-vel|cartesian|scl)(?![\w-])|Point and Go|Cartesian", re.IGNORECASE
)
"""A real system's name as a word (not the .png of a picture's address), or its long name."""
TLX_BY_KEYBOARD = {subscale.key: 5 * (i + 2) for i, subscale in enumerate(TLX_SUBSCALES)}
LIKERT = {item.key: 7 - i for i, item in enumerate(LIKERT_ITEMS)}
TRIAL_END_TIMEOUT_S = 60.0


def live_wait(condition):
    """A live session's page on a loaded machine (sessions start, the view is drawn in
    software): a longer wait than the other pages'."""
    return until(condition, timeout_s=TRIAL_END_TIMEOUT_S, poll_s=0.1)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A migrated SQLite database with a shortened study and two participants: the
    walker's token, the other's, and the database's URL."""
    folder = tmp_path_factory.mktemp("walk")
    url = sqlite_url(folder / "study.db")
    upgrade(url)
    preset_file = folder / "short-study.toml"
    preset_file.write_text(SHORT_PRESET.format(limit=TIME_LIMIT_S))
    engine = make_engine(url)
    with Session(engine) as session:
        _, participants = create_study(
            session,
            load_preset_file(preset_file),
            2,
            contact=LAB_CONTACT,
            known_systems=SYSTEM_NAMES,
            seed=11,
        )
        tokens = [participant.token for participant in participants]
    engine.dispose()
    return url, tokens[0], tokens[1]


@pytest.fixture(scope="module")
def study_server(study, tmp_path_factory):
    url, _, _ = study
    log = tmp_path_factory.mktemp("walk-log") / "server.log"
    with running_server(log=log, environment={"POINTANDGO_DATABASE_URL": url}) as server:
        yield server


README_PICTURES = {"welcome", "consent", "joystick", "tutorial", "trial-ended", "tlx", "ranking"}
"""The steps photographed for the README (--pictures docs/images); with --pictures the
others go to the test's folder."""
VIEWPORT = {"width": 1280, "height": 720}
ZOOMED = {"width": 640, "height": 360}
"""1280 x 720 at 200 % zoom, in CSS pixels."""
MIN_TARGET_PX = 44
"""Buttons, fields and marks are at least this big on every side (WCAG 2.5.5's size)."""
TARGETS = "main button, main select, main input[type=number], main input[type=text], .mark, .check label"


class Walk:
    """The participant's browser page, and what every page of the walk is checked for."""

    def __init__(self, page, picture, tmp_path: Path, other_token: str) -> None:
        self.page, self.other_token = page, other_token
        self.picture, self.tmp_path = picture, tmp_path
        self.number = 0
        self.received: list[str] = []
        page.on("websocket", self._listen)

    def _listen(self, socket) -> None:
        if "/ws/sessions/" in socket.url:
            socket.on("framereceived", lambda payload: self.received.append(str(payload)))

    def arrive(self, number: int, title: str, name: str) -> None:
        """The page of step ``number`` is on show: its title, heading, blinding and axe."""
        page = self.page
        heading = f"Step {number} of {STEPS}: {title}"
        wait(lambda: page.title().startswith(heading))
        assert page.title() == f"{heading} - Robot arm study"
        assert page.get_by_role("heading", level=1).first.text_content().strip() == heading
        html = page.content()
        assert not REAL_NAMES.search(html), REAL_NAMES.search(html)
        assert self.other_token not in html
        results = Axe().run(page)
        assert results.violations_count == 0, results.generate_report()
        small = page.locator(TARGETS).evaluate_all(
            f"""els => els.filter((e) => e.offsetParent !== null).map((e) => e.getBoundingClientRect())
                .filter((r) => r.width < {MIN_TARGET_PX} || r.height < {MIN_TARGET_PX}).length"""
        )
        assert small == 0, f"{small} targets smaller than {MIN_TARGET_PX} px"
        page.set_viewport_size(ZOOMED)
        overflow = page.evaluate(
            "document.documentElement.scrollWidth - document.documentElement.clientWidth"
        )
        assert overflow <= 0, "at 200 % zoom the page reflows instead of scrolling sideways"
        page.set_viewport_size(VIEWPORT)
        self.number = number
        self.shoot(name)

    def shoot(self, step: str) -> None:
        """With --pictures, a screenshot of the step: for the README if it is one of
        README_PICTURES, else into the test's folder (to look at)."""
        into = None if step in README_PICTURES else self.tmp_path
        self.picture(self.page, f"participant-{self.number:02d}-{step}.png", into)

    def press(self, name: str) -> None:
        self.page.get_by_role("button", name=name, exact=True).click()

    def run_trial(self, drive) -> None:
        """Start, wait for the live view, ``drive`` it, and go on once the trial has ended."""
        page = self.page
        self.press("Start")
        live_wait(lambda: page.locator("#hud-connection").text_content() == "connected")
        # The page sends nothing until its view has drawn (the trial's clock starts then):
        # a key pressed before is not the trial's.
        live_wait(lambda: page.evaluate("(window.pointandgoLive.hud || {}).started === true"))
        drive(page)
        ended = page.locator("#trial-ended")
        ended.wait_for(timeout=TRIAL_END_TIMEOUT_S * 1000)
        # How it ended when the socket's close says it (4000); when the session's end
        # reaches the socket before the stored outcome does (4410), only that it ended.
        said = ended.text_content()
        assert "Time is up: this run has ended." in said or "This run has ended." in said, said
        assert page.evaluate("document.activeElement.id") == "continue"
        # The HUD beside it says the run has ended too: the time it ended at (when the
        # state that says how came before the socket's close), not the last clock seen.
        assert page.locator("#hud-robot").text_content() == "stopped: this run has ended"
        ended_at = f"time is up: {LIMIT_WORDS} of {LIMIT_WORDS}"
        assert page.locator("#hud-time").text_content() in (ended_at, "the run has ended")


def _back_stays_on_the_current_step(page, server: str, token: str) -> None:
    """Back to the welcome, which is done: the consent still, with a notice saying so;
    Forward again: the notice goes (issue 18, item 10)."""
    page.go_back()
    notice = page.locator("#back-notice")
    wait(lambda: notice.count() == 1)
    assert page.url == f"{server}/p/{token}", "still in the study"
    assert page.title().startswith("Step 2 of"), "the current step, not the one done"
    assert notice.text_content().startswith("Step 1 is done")
    page.go_forward()
    wait(lambda: notice.count() == 0)
    assert page.title().startswith("Step 2 of")


def _back_during_a_run_asks_first(page) -> None:
    """Back from a run's page asks first; Cancel stays in the run, whose entry is back."""
    with page.expect_event("dialog") as asked:
        page.go_back()
    assert asked.value.message.startswith("Leave this run?")
    asked.value.dismiss()
    wait(lambda: page.evaluate("history.state && history.state.run === true"))
    # Still in the run: its states come again. (While the page asked, its timers stood
    # still; on a loaded machine its first check after may find them late: said so.)
    assert page.title().startswith("Step 5 of"), "still on the tutorial's page"
    live_wait(lambda: page.locator("#hud-connection").text_content() == "connected")


def _answer_scale(page, title: str, mark: int) -> None:
    group = page.get_by_role("group", name=re.compile(f"^{re.escape(title)}"))
    group.get_by_role("radio", name=re.compile(f"^{mark}(,|$)")).check()


def _tlx_by_keyboard(page) -> None:
    """Each group: Tab into it, Space takes its first mark (0), each arrow the next
    (5 more); then Tab to Continue and Enter. Focus is visible all the way."""
    page.get_by_role("heading", level=1).click()  # the start of the tab order: here
    for key in (subscale.key for subscale in TLX_SUBSCALES):
        page.keyboard.press("Tab")
        assert page.evaluate("document.activeElement.name") == key
        page.keyboard.press("Space")
        for _ in range(TLX_BY_KEYBOARD[key] // 5):
            page.keyboard.press("ArrowRight")
        outline = page.evaluate("getComputedStyle(document.activeElement).outlineStyle")
        assert outline != "none", "the focused mark shows its focus"
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.textContent") == "Continue"
    page.keyboard.press("Enter")


def _push_forward_and_switch_mode(page) -> None:
    page.evaluate("window.__pad.axes[1] = -1")  # the stick pushed forward
    live_wait(lambda: page.evaluate("window.pointandgoLive.hud && window.pointandgoLive.hud.t > 0.5"))
    assert page.locator("#hud-time").text_content().endswith(f" of {LIMIT_WORDS}"), (
        "the time is shown against the limit"
    )
    page.evaluate("window.__pad.pressed[0] = true")  # the mode button
    live_wait(lambda: page.locator("#hud-mode").text_content() == "rotation")
    page.evaluate("window.__pad.pressed[0] = false; window.__pad.axes[1] = 0")
    # At 200 % zoom the HUD is under the view: its time, mode and gripper stay over it.
    page.set_viewport_size(ZOOMED)
    glance, view = page.locator("#hud-glance").bounding_box(), page.locator("#view").bounding_box()
    assert glance is not None
    assert view is not None
    assert glance["y"] >= view["y"], "over the view"
    assert glance["y"] + glance["height"] <= min(ZOOMED["height"], view["y"] + view["height"]), "in sight"
    assert "rotation" in page.locator("#hud-glance").text_content()
    page.set_viewport_size(VIEWPORT)


def _keys_and_the_mapped_switch(page) -> None:
    """The gamepad unplugged, then drive with the keyboard: I forward, and Space, mapped
    to mode on the joystick step; the unplugging is said. (The switch first: it is what
    the trial must record before its time is up, and a starved page takes seconds for
    each of these.)"""
    live_wait(lambda: page.text_content("#hud-input") == "fake flight stick")  # seen before it goes
    page.evaluate("Navigator.prototype.getGamepads = () => []")
    page.get_by_role("heading", level=1).click()
    page.keyboard.down("KeyI")
    page.keyboard.press("Space")
    live_wait(lambda: page.locator("#hud-mode").text_content() == "rotation")
    page.keyboard.up("KeyI")
    live_wait(lambda: "no longer seen" in page.text_content("#hud-notice"))


@pytest.mark.pictures
def test_a_participant_walks_the_study_in_a_browser(browser, study, study_server, picture, tmp_path, request):
    url, token, other_token = study
    context = browser.new_context(viewport=VIEWPORT)
    context.add_init_script(FAKE_GAMEPAD)
    if not request.config.getoption("--pictures"):
        stand_in_views(context)
    page = context.new_page()
    walk = Walk(page, picture, tmp_path, other_token)
    page.goto(f"{study_server}/p/{token}")

    walk.arrive(1, "Welcome", "welcome")
    walk.press("Start")

    walk.arrive(2, "Consent", "consent")
    _back_stays_on_the_current_step(page, study_server, token)
    walk.press("I agree: continue")  # not ticked: said beside the box, nothing sent
    error = page.locator("#error-consent")
    wait(lambda: "tick the box" in error.text_content())
    assert page.get_by_role("checkbox").get_attribute("aria-describedby") == "error-consent"
    page.get_by_role("checkbox", name=re.compile("I agree to take part")).check()
    walk.press("I agree: continue")

    walk.arrive(3, "About you", "about-you")
    age = page.get_by_role("spinbutton", name="Your age in years")
    for typed in ("17", "12.5"):
        age.fill(typed)
        walk.press("Continue")
        wait(lambda: "whole number of years, from 18 to 120" in page.text_content("#error-age"))
        assert age.get_attribute("aria-invalid") == "true"
        assert page.title().startswith("Step 3 of"), "nothing was sent"
    age.fill("40")
    # The server's own refusal (as study.protocol.questionnaires words it) goes beside its field, whole.
    refusal = "age: 40 is not a valid age; valid: a whole number of years from 18 to 120, or no answer"
    page.route("**/steps/about-you", lambda route: route.fulfill(status=422, json={"detail": refusal}))
    walk.press("Continue")
    said = "40 is not a valid age. It can be a whole number of years from 18 to 120, or no answer."
    wait(lambda: page.text_content("#error-age") == said)
    assert page.text_content("#form-error") == ""
    page.unroute("**/steps/about-you")
    page.get_by_role("textbox", name="Your gender, in your own words").fill("woman")
    page.get_by_role("combobox", name="Which hand do you use most?").select_option("left")
    walk.press("Continue")

    walk.arrive(4, "Your joystick", "joystick")
    page.evaluate("window.__pad.axes[1] = -0.8")
    wait(lambda: float(page.text_content("#out-y")) > 0.5)
    page.evaluate("window.__pad.axes[1] = 0")
    add_mode = page.get_by_role("button", name="Add an input for switch mode")
    add_mode.focus()  # by keyboard: Enter on "Add", then the key to add
    page.keyboard.press("Enter")
    page.keyboard.press("Space")
    wait(lambda: "key Space" in page.text_content("#inputs-mode"))
    assert (
        page.evaluate("document.activeElement.getAttribute('aria-label')") == "Add an input for switch mode"
    )
    page.get_by_role("button", name="Add an input for close the gripper").click()
    page.evaluate("window.__pad.pressed[5] = true")  # a switch that presents itself as a gamepad button
    wait(lambda: "gamepad button 5" in page.text_content("#inputs-close"))
    page.evaluate("window.__pad.pressed[5] = false")
    page.get_by_role("button", name="Add an input for forward (y +)").click()
    page.evaluate("window.__pad.axes[3] = 1")  # a sip-and-puff device that presents itself as an axis
    wait(lambda: "gamepad axis 3 +" in page.text_content("[id='inputs-y+']"))
    page.evaluate("window.__pad.axes[3] = 0")
    # Nothing left to open the gripper: said before anything is stored.
    page.get_by_role("button", name="Clear the inputs for open the gripper").click()
    page.get_by_role("spinbutton", name="open button").fill("")
    walk.press("Continue with this mapping")
    wait(lambda: "Nothing is set for: open the gripper" in page.text_content("#form-error"))
    assert page.title().startswith("Step 4 of")
    page.get_by_role("spinbutton", name="open button").fill("1")
    walk.press("Continue with this mapping")

    walk.arrive(5, "System A: how it works", "tutorial")
    # the participant's own keys and buttons, as the joystick step learned them
    words = " ".join(page.locator(".tutorial .prose").text_content().split())
    assert "M or Space or gamepad button 0 switches between them" in words
    # open: its keys cleared on the joystick step, button 1 typed in
    assert "C or gamepad button 2 or gamepad button 5 closes the gripper, gamepad button 1 opens it" in words
    picture_url = page.get_by_role("img").get_attribute("src")
    assert picture_url == f"/p/{token}/tutorial.png"
    assert page.request.get(f"{study_server}{picture_url}").headers["content-type"] == "image/png"
    walk.press("Try it")
    live_wait(lambda: page.locator("#hud-connection").text_content() == "connected")
    walk.arrive(5, "System A: how it works", "tutorial-try")
    _back_during_a_run_asks_first(page)
    walk.press("Continue")

    walk.arrive(6, "System A: trial 1 of 1", "trial")
    walk.run_trial(_push_forward_and_switch_mode)
    walk.shoot("trial-ended")
    walk.press("Continue")

    walk.arrive(7, "System A: how demanding it was", "tlx")
    walk.press("Continue")  # nothing chosen: each group says so, the first is focused
    wait(lambda: page.locator("#error-mental").text_content() != "")
    assert page.evaluate("document.activeElement.name") == "mental"
    assert page.locator("input[type=radio]:checked").count() == 0, "nothing is preselected"
    _tlx_by_keyboard(page)

    walk.arrive(8, "System A: what you think of it", "likert")
    for item in LIKERT_ITEMS[:2]:
        _answer_scale(page, item.title, LIKERT[item.key])
    page.reload()  # the marks given are a draft in the tab (the database check: stored at the submit only)
    wait(lambda: page.locator("input[type=radio]:checked").count() == 2)
    for item in LIKERT_ITEMS[:2]:
        assert page.locator(f"input[name={item.key}][value='{LIKERT[item.key]}']").is_checked()
    for item in LIKERT_ITEMS[2:]:
        _answer_scale(page, item.title, LIKERT[item.key])
    walk.press("Continue")

    walk.arrive(9, "System B: how it works", "tutorial-b")
    drafts = "Object.keys(sessionStorage).filter((name) => name.startsWith('pointandgo-draft:'))"
    assert page.evaluate(drafts) == [], "each draft went once its step was done"
    walk.press("Continue")

    walk.arrive(10, "System B: trial 1 of 1", "trial-b")
    walk.run_trial(_keys_and_the_mapped_switch)
    page.keyboard.press("Space")  # mapped to mode, and yet it presses the focused Continue

    walk.arrive(11, "System B: how demanding it was", "tlx-b")
    for subscale in TLX_SUBSCALES:
        _answer_scale(page, subscale.title, 50)
    walk.press("Continue")

    walk.arrive(12, "System B: what you think of it", "likert-b")
    for item in LIKERT_ITEMS:
        _answer_scale(page, item.title, 4)
    walk.press("Continue")

    walk.arrive(13, "Rank the systems", "ranking")
    page.get_by_role("combobox", name="1st (best)").select_option("System B")
    page.get_by_role("combobox", name="2nd").select_option("System B")
    walk.press("Continue")  # a system twice: said, nothing sent
    wait(lambda: "one place only" in page.locator("#error-order").text_content())
    page.get_by_role("combobox", name="2nd").select_option("System A")
    walk.press("Continue")

    walk.arrive(14, "Thank you", "finish")
    page.reload()  # the link brings the participant back to where they are
    walk.arrive(14, "Thank you", "finish")
    received = "\n".join(walk.received)
    assert '"System A"' in received, "the HUD names the system by its label"
    assert not REAL_NAMES.search(received), REAL_NAMES.search(received)
    context.close()

    _everything_is_in_the_database(url, token)


def _everything_is_in_the_database(url: str, token: str) -> None:
    engine = make_engine(url)
    with Session(engine) as session:
        stored = session.exec(select(Participant).where(col(Participant.token) == token)).one()
        assert stored.status == "finished"
        assert (stored.age, stored.gender, stored.handedness) == (40, "woman", "left")
        assert stored.consented_at is not None
        assert stored.mapping is not None
        assert {"key": "Space"} in stored.mapping["inputs"]["mode"]
        assert {"button": 5} in stored.mapping["inputs"]["close"]
        assert {"axis": 3, "sign": 1} in stored.mapping["inputs"]["y+"]
        responses = {
            r.step_key: r
            for r in session.exec(select(Response).where(col(Response.participant_id) == stored.id))
        }
        assert sorted(responses) == sorted(["about-you", "b1-tlx", "b1-likert", "b2-tlx", "b2-likert"])
        assert responses["b1-tlx"].answers == TLX_BY_KEYBOARD
        assert responses["b1-likert"].answers == LIKERT
        assert responses["b2-tlx"].answers == {subscale.key: 50 for subscale in TLX_SUBSCALES}
        assert [responses["b1-tlx"].system, responses["b2-tlx"].system] == stored.system_order
        ranking = session.exec(select(Ranking).where(col(Ranking.participant_id) == stored.id)).one()
        assert ranking.systems == [stored.system_order[1], stored.system_order[0]]

        trials = session.exec(select(Trial).where(col(Trial.participant_id) == stored.id)).all()
        recorded = sorted((t for t in trials if t.kind == "recorded"), key=lambda t: t.block)
        assert [(t.step_key, t.outcome) for t in recorded] == [
            ("b1-trial-1", "timeout"),
            ("b2-trial-1", "timeout"),
        ]
        assert [t.outcome for t in trials if t.kind == "free"] == ["abandoned"]
        for trial in recorded:
            batches = session.exec(
                select(TickBatch).where(col(TickBatch.trial_id) == trial.id).order_by(col(TickBatch.seq))
            ).all()
            assert [b.seq for b in batches] == list(range(len(batches)))
            assert sum(b.n_ticks for b in batches) == trial.ticks
            assert batches[-1].t_last >= TIME_LIMIT_S - 0.02
            assert trial.mode_switches is not None
            assert trial.mode_switches >= 1
            kinds = {
                e.kind for e in session.exec(select(TrialEvent).where(col(TrialEvent.trial_id) == trial.id))
            }
            assert {"start", "mode_switch", "timeout"} <= kinds
    engine.dispose()


def test_an_unknown_link_says_so_in_words(browser, study_server):
    page = browser.new_page()
    response = page.goto(f"{study_server}/p/not-a-link")
    assert response is not None
    assert response.status == 404
    assert page.title() == "This link is not valid - Robot arm study"
    results = Axe().run(page)
    assert results.violations_count == 0, results.generate_report()
    page.close()


def test_the_participant_pages_load_nothing_from_another_site():
    templates = Path(__file__).resolve().parents[2] / "web" / "templates"
    for template in [*templates.glob("participant/*.html"), templates / "live_view.html"]:
        assert not re.search(r"(src|href)=\"(https?:)?//", template.read_text()), template.name


def _mapping(*path: str, value: object = None) -> dict:
    """A mapping the joystick page could save, with the field at ``path`` set to ``value``."""
    mapping: dict = {
        "deadZone": 0.1,
        "axes": {"x": [0, 1], "y": [1, -1], "twist": None},
        "buttons": {"mode": 0, "open": None, "close": 2},
        "twistButtons": [4, 5],
        "inputs": {
            name: [] for name in ("x+", "x-", "y+", "y-", "twist+", "twist-", "mode", "open", "close")
        },
    }
    mapping["inputs"]["mode"] = [{"key": "Space"}, {"button": 7}, {"axis": 3, "sign": -1}]
    if path:
        *parents, last = path
        place = mapping
        for parent in parents:
            place = place[parent]
        place[last] = value
    return mapping


USABLE = [_mapping(), {key: value for key, value in _mapping().items() if key != "inputs"}]
"""The second: no ``inputs``, the page's default keys."""
NOT_USABLE = [
    _mapping("axes", "x", value=[0, 0]),
    _mapping("axes", "y", value=[16, 1]),
    _mapping("axes", "twist", value=[2, True]),
    _mapping("buttons", "mode", value=-1),
    _mapping("buttons", "open", value=32),
    _mapping("deadZone", value=0.95),
    _mapping("deadZone", value="0.1"),
    _mapping("twistButtons", value=[4]),
    _mapping("inputs", "mode", value=[{"key": "a b"}]),
    _mapping("inputs", "mode", value=[{"key": "KeyA", "button": 1}]),
    _mapping("inputs", "close", value=[{"axis": 1}]),
    _mapping("inputs", "y+", value=[{"button": 1}] * 9),
    _mapping("inputs", "jump", value=[]),
]


def _server_takes(mapping: dict) -> bool:
    try:
        InputMapping.model_validate_json(json.dumps(mapping))
    except ValidationError:
        return False
    return True


def test_the_page_and_the_server_accept_the_same_mappings(browser, study_server):
    """input.js's mappingProblems and the API's InputMapping are one contract."""
    page = browser.new_page()
    page.goto(f"{study_server}/joystick")
    for mapping in [*USABLE, *NOT_USABLE]:
        by_page = page.evaluate("(m) => PointAndGoInput.mappingProblems(m).length === 0", mapping)
        assert by_page == _server_takes(mapping) == (mapping in USABLE), mapping
    page.close()


def test_without_webgl_the_trial_says_so_and_cannot_start(playwright, study, study_server):
    """The other participant, at their first tutorial, in a browser without WebGL."""
    _, _, token = study
    api = f"{study_server}/api/p/{token}"
    with chromium(playwright, "--disable-webgl", "--disable-3d-apis") as no_webgl:
        page = no_webgl.new_page()
        for key, body in (
            ("welcome", {}),
            ("consent", {"consent": True}),
            ("about-you", {}),
            ("joystick", {}),
        ):
            assert page.request.post(f"{api}/steps/{key}", data=body).ok
        page.goto(f"{study_server}/p/{token}")
        assert page.get_by_role("button", name="Try it").is_disabled()
        assert "cannot draw the 3D view" in page.text_content("#start-error")
