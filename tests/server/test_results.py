"""The Results page and its figures, on studies made through the real flow (the export's
walk, tests/study/export_data.py): the tables and tests shown are the analysis of the
study's frames, the figures valid PNG and SVG, and a study with too little data says
what is missing. On SQLite only (tests/databases.py ``ON_SQLITE``)."""

from __future__ import annotations

import html
import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from collections.abc import Iterator

import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from pwdlib import PasswordHash
from sqlmodel import Session

from server.settings import Settings
from server.webapp.app import create_app
from study.accounts import passwords
from study.analysis import analyze
from study.analysis.layout import mean_se
from study.analysis.options import Options
from study.export import frames
from study.participants.enrolment import create_study
from study.participants.progress import current_step
from study.protocol.presets import Preset
from study.storage.database import make_engine
from study.storage.tables import Study
from tests.databases import ON_SQLITE
from tests.lab import LAB_CONTACT
from tests.server.admin import CHEAP_ARGON2, log_in, make_account
from tests.study.export_data import SHORT, SYSTEMS, MadeStudy, do_step

pytestmark = ON_SQLITE

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def walked_study(engine, participants: int, finishing: int) -> int:
    """A study of the short preset (one task, two systems, a ranking) in which the
    first ``finishing`` participants walk every step; the others only enrol."""
    with Session(engine) as session:
        study, people = create_study(
            session, SHORT, participants, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=5, name="Results"
        )
        made = MadeStudy(study, people)
        for number, participant in enumerate(people[:finishing], start=1):
            step = 0
            while current_step(session, participant).kind != "finish":
                step += 1
                do_step(session, made, participant, number * 7 + step)
        assert study.id is not None
        return study.id


@pytest.fixture(scope="module")
def full_site(module_database_url) -> Iterator[tuple[TestClient, sa.Engine, int]]:
    """A study of five, four walked to the end, on a database of the module's: a client
    logged in on an app on it, its engine and the study's id. Its tests only read it."""
    engine = make_engine(module_database_url)
    with pytest.MonkeyPatch.context() as patch:  # cheap argon2, as the function fixtures have it
        patch.setattr(passwords, "_hasher", PasswordHash((CHEAP_ARGON2,)))
        passwords.dummy_hash.cache_clear()
        study_id = walked_study(engine, participants=5, finishing=4)
        account = make_account(engine)
        app = create_app(Settings(viewer=False, max_sessions=3, database_url=module_database_url))
        with TestClient(app) as client:
            assert log_in(client, account.name, account.password).status_code == 303
            yield client, engine, study_id
    passwords.dummy_hash.cache_clear()
    engine.dispose()


def test_the_results_page_shows_the_tables_and_tests_of_the_studys_frames(full_site):
    admin_client, engine, full_study = full_site
    response = admin_client.get(f"/admin/studies/{full_study}/results")
    assert response.status_code == 200, response.text
    page = response.text
    with Session(engine) as session:
        stored = session.get(Study, full_study)
        analysis = analyze(frames(session, full_study), preset=Preset.from_protocol(stored.protocol))
    for row in analysis.table2.itertuples():
        assert mean_se(row.mean, row.se, 1) in page
    for heading in (
        "Table I: time and preference",
        "Table II: per task and overall",
        "Repeated-measures ANOVA",
        "Post-hoc paired t-tests",
        "Wilcoxon signed-rank",
        "Left out",
        "Recorded trials",
    ):
        assert heading in page
    # P05 only enrolled: left out of every analysis, and said so.
    assert "P05" in page
    assert "enrolled; no data yet" in page
    assert f"/admin/studies/{full_study}/results/completion_time.svg" in page
    assert f"/admin/studies/{full_study}/results/likert_radar.png" in page


def test_the_page_takes_the_correction_and_the_standard_errors_unit_as_query_parameters(full_site):
    admin_client, engine, full_study = full_site
    response = admin_client.get(f"/admin/studies/{full_study}/results?correction=bonferroni&se=pooled")
    assert response.status_code == 200, response.text
    with Session(engine) as session:
        stored = session.get(Study, full_study)
        analysis = analyze(
            frames(session, full_study),
            preset=Preset.from_protocol(stored.protocol),
            options=Options(correction="bonferroni", se="pooled"),
        )
    for row in analysis.table2.itertuples():
        assert mean_se(row.mean, row.se, 1) in response.text
    assert "Bonferroni-corrected over the pairs of a task and metric" in response.text
    assert "the paper names no correction" in response.text
    assert "pooled as one observation" in response.text
    assert '<option value="bonferroni" selected>' in response.text
    default = admin_client.get(f"/admin/studies/{full_study}/results").text
    assert "Holm-corrected over the pairs of a task and metric" in default
    assert "standard error over participants" in default
    assert "No trial ended at the time limit." in default


@pytest.mark.parametrize(
    ("query", "said"),
    [
        ("correction=sidak", "correction 'sidak' is not one of holm, bonferroni, none"),
        ("se=trials", "se 'trials' is not one of participants, pooled"),
    ],
)
def test_an_unknown_correction_or_unit_is_a_400_naming_the_valid_ones(full_site, query, said):
    admin_client, _, full_study = full_site
    response = admin_client.get(f"/admin/studies/{full_study}/results?{query}")
    assert response.status_code == 400
    assert said in html.unescape(response.text)


@pytest.mark.parametrize("figure", ["completion_time", "likert_radar"])
def test_the_figures_are_served_as_png_and_svg(full_site, figure):
    admin_client, _, full_study = full_site
    png = admin_client.get(f"/admin/studies/{full_study}/results/{figure}.png")
    assert png.status_code == 200
    assert png.headers["content-type"] == "image/png"
    assert png.content.startswith(PNG_SIGNATURE)
    svg = admin_client.get(f"/admin/studies/{full_study}/results/{figure}.svg")
    assert svg.status_code == 200
    assert svg.headers["content-type"].startswith("image/svg+xml")
    assert ElementTree.fromstring(svg.content).tag == "{http://www.w3.org/2000/svg}svg"


def test_an_unknown_figure_or_study_is_a_404_that_says_what_there_is(full_site):
    admin_client, _, full_study = full_site
    response = admin_client.get(f"/admin/studies/{full_study}/results/histogram.png")
    assert response.status_code == 404
    assert "likert_radar, completion_time" in response.text
    assert admin_client.get(f"/admin/studies/{full_study}/results/likert_radar.pdf").status_code == 404
    assert admin_client.get(f"/admin/studies/{full_study + 99}/results").status_code == 404


def test_a_study_with_too_little_data_says_what_is_missing(admin_client, engine):
    study_id = walked_study(engine, participants=3, finishing=1)
    response = admin_client.get(f"/admin/studies/{study_id}/results")
    assert response.status_code == 200, response.text
    page = response.text
    assert "No results yet" not in page  # one participant's means are shown
    assert "no ANOVA, 1 participant with every cell (at least 3 needed)" in page
    assert "P02" in page
    assert "P03" in page
    empty = walked_study(engine, participants=2, finishing=0)
    response = admin_client.get(f"/admin/studies/{empty}/results")
    assert response.status_code == 200
    assert "No results yet" in response.text
    missing = admin_client.get(f"/admin/studies/{empty}/results/completion_time.svg")
    assert missing.status_code == 404
    assert "no data for completion_time yet" in missing.text


def test_the_results_need_a_login(full_site):
    admin_client, _, full_study = full_site
    client = TestClient(admin_client.app)  # the same app, no login cookie
    response = client.get(f"/admin/studies/{full_study}/results", follow_redirects=False)
    assert response.status_code == 303
    assert response.headers["location"].startswith("/admin/login")
    figure = client.get(f"/admin/studies/{full_study}/results/completion_time.png", follow_redirects=False)
    assert figure.status_code == 303


def test_the_page_knows_every_figure_and_format_the_analysis_draws():
    from server.webapp.routes.admin.results import FIGURE_TITLES, MEDIA_TYPES
    from study.analysis.figures import FIGURES, FORMATS

    assert list(FIGURE_TITLES) == list(FIGURES)
    assert list(MEDIA_TYPES) == list(FORMATS)


def test_the_app_and_the_command_line_load_no_statistics_until_asked():
    """pingouin and matplotlib take seconds to import: not for every `pointandgo` command."""
    probe = (
        "import sys, server.cli, server.webapp.app; "
        "print(sorted(m for m in ('pingouin', 'matplotlib', 'study.analysis.analysis') if m in sys.modules))"
    )
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert loaded.stdout.strip() == "[]"


def test_who_counts_names_the_systems_that_have_no_data_yet(admin_client, engine):
    """One participant through their first block only: one system has data. "Every task and
    system" is of those with data, and the page says which have none yet."""
    with Session(engine) as session:
        study, people = create_study(
            session, SHORT, 1, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=5, name="Part way"
        )
        made, (first,) = MadeStudy(study, people), people
        step = 0
        while current_step(session, first).block != 2:
            step += 1
            do_step(session, made, first, step)
        later = first.system_order[1]
        study_id = study.id
    page = admin_client.get(f"/admin/studies/{study_id}/results").text
    said = "Completion time [s]: 1 participant with every task \N{MULTIPLICATION SIGN} system that has data"
    said += f" ({later}: none yet)"
    assert said in page
    empty = walked_study(engine, participants=1, finishing=0)
    assert "Completion time [s]: no data yet" in admin_client.get(f"/admin/studies/{empty}/results").text
