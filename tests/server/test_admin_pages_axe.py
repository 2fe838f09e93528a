"""The experimenter's pages in a real browser (Debian's headless Chromium through
Playwright) on a real server: axe-core finds no accessibility violation on any of
them, with a form's error shown too, and the copy button puts the link on the
clipboard."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from sqlmodel import Session, select

from server.background import running_server
from study.participants.enrolment import create_study
from study.participants.invalidation import invalidate_trial
from study.participants.notes import add_note
from study.storage.database import make_engine, upgrade
from study.storage.tables import Participant, Trial
from tests.databases import sqlite_url
from tests.lab import LAB_CONTACT
from tests.server.admin import PASSWORD, make_account
from tests.study.test_progress import SHORT, SYSTEMS, walk_to
from tests.waiting import until

playwright_api = pytest.importorskip("playwright.sync_api")
axe = pytest.importorskip("axe_playwright_python.sync_playwright")

from tests.browser.conftest import chromium  # noqa: E402  (needs playwright)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Iterator[tuple[str, int]]:
    """A server on a database with an account and a study part way: P01 has trials (one
    marked invalid), a note; P02 has not begun. The base URL and the study's id."""
    folder = tmp_path_factory.mktemp("admin-axe")
    url = sqlite_url(folder / "study.db")
    upgrade(url)
    engine = make_engine(url)
    make_account(engine)
    with Session(engine) as session:
        study, _ = create_study(
            session, SHORT, 2, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=5, actor="cli:test"
        )
        first = session.exec(select(Participant).where(Participant.code == "P01")).one()
        walk_to(session, first, "b1-tlx")
        (recorded,) = session.exec(select(Trial).where(Trial.step_key == "b1-trial-1")).all()
        invalidate_trial(session, recorded.id, "the arm stalled", actor="cli:test")
        add_note(session, first, "Wore glasses.", actor="cli:test")
        study_id = study.id
    engine.dispose()
    with running_server(log=folder / "server.log", environment={"POINTANDGO_DATABASE_URL": url}) as base:
        yield base, study_id


@pytest.fixture(scope="module")
def page(site):
    base, _ = site
    with playwright_api.sync_playwright() as running, chromium(running) as browser:
        context = browser.new_context(base_url=base)
        context.grant_permissions(["clipboard-read", "clipboard-write"])
        opened = context.new_page()
        opened.goto("/admin/login")
        opened.fill("#name", "alice")
        opened.fill("#password", PASSWORD)
        opened.click("button[type=submit]")
        opened.wait_for_url("**/admin/")
        yield opened
        context.close()


def no_violations(page) -> None:
    results = axe.Axe().run(page)
    assert results.violations_count == 0, results.generate_report()


@pytest.mark.parametrize(
    "path",
    [
        "/admin/",
        "/admin/studies/new",
        "/admin/studies/{study}",
        "/admin/studies/{study}/participants/P01",
        "/admin/studies/{study}/participants/P02",
        "/admin/audit",
    ],
)
def test_every_admin_page_has_no_axe_violation(page, site, path):
    _, study_id = site
    response = page.goto(path.format(study=study_id))
    assert response is not None
    assert response.status == 200
    no_violations(page)


def test_a_form_with_its_error_shown_has_no_axe_violation(page, site):
    _, study_id = site
    page.goto(f"/admin/studies/{study_id}/participants/P02")
    page.fill("#dead_zone", "2")
    page.click("text=Save the input settings")
    page.wait_for_selector("#input-error")
    assert "dead_zone" in page.text_content("#input-error")
    no_violations(page)


def test_the_copy_button_puts_the_link_on_the_clipboard(page, site):
    _, study_id = site
    page.goto(f"/admin/studies/{study_id}/participants/P02")
    link = page.input_value("#participant-link")
    page.click("text=Copy the link")
    page.wait_for_selector("text=Copied.")
    assert page.evaluate("navigator.clipboard.readText()") == link


def test_a_refused_setting_is_focused_and_marked_with_no_axe_violation(page):
    """The settings form of a study nobody has started: a speed cap past the arm's and a
    pause longer than the trial are both said, both fields marked, the first focused."""
    page.goto("/admin/studies/new")
    page.click("form[action='/admin/studies'] button[type=submit]")  # the first preset
    page.wait_for_selector("#s-linear_speed_m_s")
    page.fill("#s-linear_speed_m_s", "100")
    page.fill("#s-trial_time_limit_s", "8")
    page.fill("#s-pause_threshold_s", "1000")
    page.click("text=Save the settings")
    page.wait_for_selector("#settings-error")
    said = page.text_content("#settings-error")
    assert "Pinch speed cap [m/s]: a number above 0 and at most 0.5, got 100." in said
    assert "Pause threshold [s]: a number above 0 and below the trial time limit (8 s), got 1000." in said
    # autofocus is applied once the page has rendered, a moment after the error is in the DOM
    # (polled from here: Playwright's own polling compiles its predicate in the page,
    # which the admin pages' CSP refuses, as it refuses any eval)
    until(lambda: page.evaluate("document.activeElement.id") == "s-linear_speed_m_s", timeout_s=10)
    marked = page.eval_on_selector_all("[aria-invalid=true]", "fields => fields.map(field => field.id)")
    assert marked == ["s-linear_speed_m_s", "s-pause_threshold_s"]
    no_violations(page)
