"""The experimenter's pages and their JSON (server/webapp/routes/admin/{studies,
participants,audit}.py), logged in through the ``admin_client`` fixture: each page
answers with what people need on it, each form does what it says and redirects with a
message, and a form with bad input says why next to it and changes nothing. On SQLite
only (tests/databases.py ``ON_SQLITE``), but for the two tests that go through the
routes' own queries."""

from __future__ import annotations

import re

import pytest
from sqlmodel import Session, select

from study.errors import StudyError
from study.participants.enrolment import create_study
from study.participants.progress import start_trial
from study.protocol.presets import PRESET_NAMES, load_preset
from study.storage.tables import AuditEntry, Participant, ParticipantNote, Study, Trial
from tests.databases import ON_BOTH, ON_SQLITE
from tests.lab import LAB_CONTACT
from tests.server.admin import admin_post, csrf_of
from tests.study.test_progress import SHORT, SYSTEMS, walk_to

# long: over 20 s of a worker's time (on SQLite alone too), scheduled first (tests/conftest.py)
pytestmark = [pytest.mark.long, ON_SQLITE]


@pytest.fixture
def study_id(engine) -> int:
    with Session(engine) as session:
        study, _ = create_study(session, SHORT, 2, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=3)
        assert study.id is not None
        return study.id


def load(engine, table, **where):
    with Session(engine) as session:
        query = select(table)
        for column, value in where.items():
            query = query.where(getattr(table, column) == value)
        return session.exec(query).all()


def participant(engine, study_id, code="P01") -> Participant:
    (found,) = load(engine, Participant, study_id=study_id, code=code)
    return found


def audit_actions(engine) -> list[str]:
    return [
        entry.action for entry in load(engine, AuditEntry) if entry.action not in ("login", "login.failed")
    ]


def followed(client, response):
    """The page a POST redirected to (303), as the browser shows it next."""
    assert response.status_code == 303, response.text
    return client.get(response.headers["location"])


# ---- the studies list and a new study ----


def test_the_studies_list_links_each_study_and_says_how_to_begin(admin_client, study_id):
    page = admin_client.get("/admin/")
    assert page.status_code == 200
    assert f'href="/admin/studies/{study_id}"' in page.text
    assert "short-walk" in page.text
    assert 'action="/admin/logout"' in page.text
    assert 'name="csrf_token"' in page.text


def test_the_new_study_page_shows_every_preset_with_its_description(admin_client):
    page = admin_client.get("/admin/studies/new")
    assert page.status_code == 200
    for name in PRESET_NAMES:
        preset = load_preset(name)
        assert f'value="{name}"' in page.text
        assert preset.title in page.text
        assert preset.description.split(".")[0] in page.text


def _chosen_presets(page: str) -> list[str]:
    radios = re.findall(r'<input type="radio" name="preset" value="([^"]+)"([^>]*)>', page)
    return [name for name, attributes in radios if "checked" in attributes]


def test_the_new_study_form_starts_with_the_papers_user_study_not_the_first_by_name(admin_client):
    """Issue 18, item 15: the first preset by name is an ablation (the rotation study)."""
    assert PRESET_NAMES[0] != "paper-user-study"
    assert _chosen_presets(admin_client.get("/admin/studies/new").text) == ["paper-user-study"]


def test_the_new_study_form_chooses_no_preset_when_the_user_study_cannot_run_here(admin_client, monkeypatch):
    from server.webapp.routes.admin import studies

    def runnable(preset):
        if preset.name == "paper-user-study":
            raise StudyError("scl: no trained weights for cabinet")
        return preset

    monkeypatch.setattr(studies, "runnable", runnable)
    page = admin_client.get("/admin/studies/new").text
    assert _chosen_presets(page) == []
    assert "no trained weights" in page


def test_creating_a_study_redirects_to_it_with_a_message_and_is_audited(admin_client, engine, experimenter):
    response = admin_post(
        admin_client,
        "/admin/studies",
        data={"preset": "paper-translation-study", "name": "Pilot", "participants": "3"},
    )
    page = followed(admin_client, response)
    (study,) = load(engine, Study)
    assert response.headers["location"] == f"/admin/studies/{study.id}"
    assert "Study" in page.text
    assert "created" in page.text
    assert [p.code for p in load(engine, Participant, study_id=study.id)] == ["P01", "P02", "P03"]
    for code in ("P01", "P02", "P03"):
        assert f"/admin/studies/{study.id}/participants/{code}" in page.text
    assert f"/admin/studies/{study.id}/export.zip" in page.text
    assert f"/admin/studies/{study.id}/results" in page.text
    assert audit_actions(engine).count("participant.add") == 3
    (made,) = load(engine, AuditEntry, action="study.create")
    assert made.actor == experimenter.name
    assert made.experimenter_id == experimenter.id
    assert "created" not in admin_client.get(f"/admin/studies/{study.id}").text.split("<h1>")[0]  # shown once


@pytest.mark.parametrize(
    "form",
    [
        {"preset": "no-such-preset", "participants": "2"},
        {"preset": "paper-user-study", "participants": "many"},
        {"preset": "paper-user-study", "participants": "-1"},
        {"preset": "paper-user-study", "participants": "100000"},
        {"preset": "paper-user-study", "participants": "1", "name": "x" * 201},
    ],
)
def test_a_new_study_with_bad_input_is_refused_next_to_the_form(admin_client, engine, form):
    response = admin_post(admin_client, "/admin/studies", data=form)
    assert response.status_code == 422
    assert 'class="errors"' in response.text
    assert "Nothing was created" in response.text
    assert 'action="/admin/studies"' in response.text  # the form is shown again
    assert load(engine, Study) == []


def test_a_study_that_does_not_exist_is_404(admin_client):
    assert admin_client.get("/admin/studies/999").status_code == 404
    assert admin_client.get("/admin/studies/999/participants/P01").status_code == 404
    assert admin_client.get("/api/admin/studies/999/participants").status_code == 404


@ON_BOTH  # every page: the routes' own queries (the studies' tallies, the audit's) on PostgreSQL too
def test_every_form_of_every_page_carries_the_logins_csrf_token(admin_client, engine, study_id):
    trials_done(engine, study_id)
    token = csrf_of(admin_client)
    for url in (
        "/admin/",
        "/admin/studies/new",
        f"/admin/studies/{study_id}",
        f"/admin/studies/{study_id}/participants/P01",
        "/admin/audit",
    ):
        page = admin_client.get(url).text
        forms = re.findall(r"<form [^>]*method=\"post\".*?</form>", page, flags=re.S)
        assert forms, url
        for form in forms:
            assert f'name="csrf_token" value="{token}"' in form, (url, form[:200])


# ---- a study's page: participants, settings, adding, closing ----


def test_the_study_page_shows_each_participants_progress(admin_client, engine, study_id):
    with Session(engine) as session:
        first = session.exec(select(Participant).where(Participant.code == "P01")).one()
        walk_to(session, first, "b1-practice-1")
    page = admin_client.get(f"/admin/studies/{study_id}")
    assert page.status_code == 200
    rows = re.findall(r"<tr>.*?</tr>", page.text, flags=re.S)
    (p01,) = [row for row in rows if ">P01<" in row]
    assert "b1-practice-1" in p01
    assert "active" in p01
    assert "png" in p01
    assert "6 of 16" in p01  # its place in the shortened plan (test_progress lists it)
    (p02,) = [row for row in rows if ">P02<" in row]
    assert "welcome" in p02
    assert "enrolled" in p02
    assert "never" in p02


def test_settings_are_saved_while_nobody_has_started(admin_client, engine, study_id):
    (study,) = load(engine, Study, id=study_id)
    form = {key: str(value) for key, value in study.settings.items() if key != "start_noise"}
    form["trial_time_limit_s"] = "90"
    response = admin_post(admin_client, f"/admin/studies/{study_id}/settings", data=form)
    page = followed(admin_client, response)
    assert "Settings saved" in page.text
    (study,) = load(engine, Study, id=study_id)
    assert study.settings["trial_time_limit_s"] == 90.0
    assert study.settings["start_noise"] is False  # an unticked checkbox
    assert "study.settings" in audit_actions(engine)


@pytest.mark.parametrize(
    ("key", "value"), [("trial_time_limit_s", "-5"), ("alpha_deg", "ninety"), ("task_order", "random")]
)
def test_bad_settings_are_refused_next_to_the_form(admin_client, engine, study_id, key, value):
    (study,) = load(engine, Study, id=study_id)
    before = dict(study.settings)
    form = {k: str(v) for k, v in study.settings.items()} | {key: value}
    response = admin_post(admin_client, f"/admin/studies/{study_id}/settings", data=form)
    assert response.status_code == 422
    assert 'id="settings-error"' in response.text
    assert f'value="{value}"' in response.text or value in response.text  # what was typed stays
    (study,) = load(engine, Study, id=study_id)
    assert study.settings == before


def test_settings_show_as_a_table_once_a_participant_has_started(admin_client, engine, study_id):
    with Session(engine) as session:
        walk_to(session, session.exec(select(Participant).where(Participant.code == "P02")).one(), "consent")
    page = admin_client.get(f"/admin/studies/{study_id}")
    assert f'action="/admin/studies/{study_id}/settings"' not in page.text
    assert "P02 started" in page.text


def test_adding_participants_says_their_codes(admin_client, engine, study_id):
    page = followed(
        admin_client, admin_post(admin_client, f"/admin/studies/{study_id}/participants", data={"count": "2"})
    )
    assert "Added 2: P03, P04" in page.text
    assert len(load(engine, Participant, study_id=study_id)) == 4


@pytest.mark.parametrize("count", ["0", "two", "1001"])
def test_adding_a_bad_number_of_participants_is_refused(admin_client, engine, study_id, count):
    response = admin_post(admin_client, f"/admin/studies/{study_id}/participants", data={"count": count})
    assert response.status_code == 422
    assert 'id="add-error"' in response.text
    assert len(load(engine, Participant, study_id=study_id)) == 2


def test_closing_asks_to_confirm_then_links_say_the_study_is_closed(admin_client, engine, study_id):
    refused = admin_post(admin_client, f"/admin/studies/{study_id}/close", data={})
    assert refused.status_code == 422
    assert 'id="close-error"' in refused.text
    assert load(engine, Study, id=study_id)[0].closed_at is None
    page = followed(
        admin_client, admin_post(admin_client, f"/admin/studies/{study_id}/close", data={"confirm": "yes"})
    )
    assert "is closed" in page.text
    assert load(engine, Study, id=study_id)[0].closed_at is not None
    token = participant(engine, study_id).token
    answer = admin_client.post(f"/api/p/{token}/steps/welcome", json={})
    assert answer.status_code == 409
    assert "this study is closed" in answer.json()["detail"]
    again = admin_post(admin_client, f"/admin/studies/{study_id}/participants", data={"count": "1"})
    assert again.status_code == 422
    assert "closed" in again.text


# ---- a participant's page ----


def test_the_participant_page_has_the_link_a_copy_button_and_a_qr_code(admin_client, engine, study_id):
    found = participant(engine, study_id)
    page = admin_client.get(f"/admin/studies/{study_id}/participants/P01")
    assert page.status_code == 200
    assert f"http://testserver/p/{found.token}" in page.text
    assert 'data-copy="participant-link"' in page.text
    assert "/static/admin.js" in page.text
    assert "<svg" in page.text
    assert "QR code of P01" in page.text
    assert page.headers["cache-control"] == "no-store"  # the secret link is not cached


def test_the_qr_code_encodes_the_link(admin_client, engine, study_id):
    import segno

    found = participant(engine, study_id)
    page = admin_client.get(f"/admin/studies/{study_id}/participants/P01")
    expected = segno.make(f"http://testserver/p/{found.token}", error="m").svg_inline(scale=4, omitsize=True)
    path = re.search(r'd="([^"]+)"', expected).group(1)
    assert path in page.text


def test_input_settings_are_saved_and_bad_ones_refused_with_nothing_changed(admin_client, engine, study_id):
    url = f"/admin/studies/{study_id}/participants/P01/input-settings"
    for bad in (
        {"dead_zone": "1.0", "speed_scale": "1"},
        {"dead_zone": "0.1", "speed_scale": "0"},
        {"dead_zone": "x", "speed_scale": "1"},
        {"dead_zone": "0.1", "speed_scale": "1", "mapping": "{not json"},
        {
            "dead_zone": "0.1",
            "speed_scale": "1",
            "mapping": '{"deadZone": 0.1}',
        },  # not the page's whole mapping
    ):
        response = admin_post(admin_client, url, data=bad)
        assert response.status_code == 422, bad
        assert 'id="input-error"' in response.text
    assert (participant(engine, study_id).dead_zone, participant(engine, study_id).speed_scale) == (0.1, 1.0)
    page = followed(
        admin_client, admin_post(admin_client, url, data={"dead_zone": "0.25", "speed_scale": "0.8"})
    )
    assert "Input settings saved" in page.text
    found = participant(engine, study_id)
    assert (found.dead_zone, found.speed_scale, found.mapping) == (0.25, 0.8, None)


def test_a_note_is_added_and_an_empty_one_refused(admin_client, engine, study_id):
    url = f"/admin/studies/{study_id}/participants/P01/notes"
    assert admin_post(admin_client, url, data={"text": "   "}).status_code == 422
    page = followed(admin_client, admin_post(admin_client, url, data={"text": "Came 10 minutes late."}))
    assert "Came 10 minutes late." in page.text
    assert [note.text for note in load(engine, ParticipantNote)] == ["Came 10 minutes late."]


def test_withdraw_and_exclude_ask_to_confirm(admin_client, engine, study_id):
    base = f"/admin/studies/{study_id}/participants"
    assert admin_post(admin_client, f"{base}/P01/withdraw", data={}).status_code == 422
    assert participant(engine, study_id).status == "enrolled"
    page = followed(admin_client, admin_post(admin_client, f"{base}/P01/withdraw", data={"confirm": "yes"}))
    assert "P01 is withdrawn" in page.text
    followed(
        admin_client,
        admin_post(admin_client, f"{base}/P02/exclude", data={"confirm": "yes", "reason": "not eligible"}),
    )
    assert participant(engine, study_id, "P02").status == "excluded"
    (entry,) = load(engine, AuditEntry, action="participant.exclude")
    assert entry.reason == "not eligible"


def trials_done(engine, study_id) -> list[Trial]:
    """P01 walked to the first trial: the tutorial's free practice and the practice trial done."""
    with Session(engine) as session:
        first = session.exec(
            select(Participant).where(Participant.study_id == study_id, Participant.code == "P01")
        ).one()
        walk_to(session, first, "b1-trial-1")
        return list(session.exec(select(Trial).where(Trial.participant_id == first.id).order_by(Trial.id)))


def test_the_trials_table_links_replays_and_offers_to_mark_a_finished_trial_invalid(
    admin_client, engine, study_id
):
    free, practice = trials_done(engine, study_id)
    page = admin_client.get(f"/admin/studies/{study_id}/participants/P01")
    assert f"/admin/trials/{practice.id}/replay" in page.text
    assert f'action="/admin/trials/{practice.id}/invalidate"' in page.text
    assert f'action="/admin/trials/{free.id}/invalidate"' not in page.text  # free practice completes nothing
    assert "12.50" in page.text  # the completion time [s] of METRICS


def test_marking_a_trial_invalid_needs_a_reason_and_queues_its_step(admin_client, engine, study_id):
    _, practice = trials_done(engine, study_id)
    url = f"/admin/trials/{practice.id}/invalidate"
    refused = admin_post(admin_client, url, data={"reason": " "})
    assert refused.status_code == 422
    assert f'id="invalidate-{practice.id}-error"' in refused.text
    assert load(engine, Trial, id=practice.id)[0].outcome == "success"
    page = followed(admin_client, admin_post(admin_client, url, data={"reason": "the arm stalled"}))
    assert "runs again next" in page.text
    (trial,) = load(engine, Trial, id=practice.id)
    assert (trial.outcome, trial.outcome_reason) == ("invalidated", "the arm stalled")
    assert participant(engine, study_id).redo_steps == ["b1-practice-1"]
    assert admin_post(admin_client, url, data={"reason": "twice"}).status_code == 422  # invalid once


def test_a_spectate_link_shows_only_for_a_live_trial(admin_client, engine, study_id):
    with Session(engine) as session:
        first = session.exec(select(Participant).where(Participant.code == "P01")).one()
        walk_to(session, first, "b1-practice-1")
        start_trial(session, first, "b1-practice-1")  # stored as running, but no session runs it here
    page = admin_client.get(f"/admin/studies/{study_id}/participants/P01")
    assert "not live on this server" in page.text
    assert f"/admin/studies/{study_id}/participants/P01/spectate" not in page.text


def test_deleting_data_needs_the_code_typed(admin_client, engine, study_id):
    trials_done(engine, study_id)
    url = f"/admin/studies/{study_id}/participants/P01/delete-data"
    refused = admin_post(admin_client, url, data={"confirm_code": "P02"})
    assert refused.status_code == 422
    assert "nothing was deleted" in refused.text
    assert len(load(engine, Trial)) == 2
    page = followed(admin_client, admin_post(admin_client, url, data={"confirm_code": "P01"}))
    assert "data were deleted" in page.text
    assert "2 trials" in page.text
    assert load(engine, Trial) == []
    assert participant(engine, study_id).data_deleted_at is not None


# ---- the audit log ----


def test_the_audit_log_shows_actions_newest_first_and_filters_by_study(admin_client, engine, study_id):
    with Session(engine) as session:
        create_study(
            session, SHORT, 1, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=4, actor="cli:someone"
        )
    followed(
        admin_client,
        admin_post(admin_client, f"/admin/studies/{study_id}/participants/P01/notes", data={"text": "A"}),
    )
    page = admin_client.get("/admin/audit")
    assert page.status_code == 200
    assert page.text.index("participant.note") < page.text.index("study.create")  # newest first
    assert "cli:someone" in page.text
    only = admin_client.get(f"/admin/audit?study={study_id}")
    assert "participant.note" in only.text
    assert "cli:someone" not in only.text
    assert admin_client.get("/admin/audit?study=").status_code == 200  # "every study"
    assert admin_client.get("/admin/audit?study=abc").status_code == 422


def test_the_audit_log_is_paged(admin_client, engine):
    with Session(engine) as session:
        create_study(
            session, SHORT, 60, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=4, actor="cli:someone"
        )  # 61 entries
    first = admin_client.get("/admin/audit")
    assert "Older" in first.text
    second = admin_client.get("/admin/audit?page=2")
    assert "Newer" in second.text
    assert "study.create" in second.text


def test_no_route_changes_or_deletes_an_audit_entry(admin_client, engine, study_id):
    from server.webapp.routes.admin import audit

    assert all(route.methods <= {"GET", "HEAD"} for route in audit.router.routes)
    followed(
        admin_client, admin_post(admin_client, f"/admin/studies/{study_id}/close", data={"confirm": "yes"})
    )
    before = [entry.model_dump() for entry in load(engine, AuditEntry)]
    token = {"X-CSRF-Token": csrf_of(admin_client)}
    for url in ("/admin/audit", "/api/admin/audit"):
        for method in ("POST", "PUT", "PATCH", "DELETE"):
            assert admin_client.request(method, url, headers=token).status_code == 405
    assert [entry.model_dump() for entry in load(engine, AuditEntry)] == before


# ---- JSON ----


@ON_BOTH  # the studies' tallies, the route's own GROUP BY, read back
def test_the_json_lists_studies_and_participants_progress(admin_client, engine, study_id):
    studies = admin_client.get("/api/admin/studies").json()
    assert [study["id"] for study in studies] == [study_id]
    assert studies[0]["participants"] == {"enrolled": 2}
    progress = admin_client.get(f"/api/admin/studies/{study_id}/participants").json()
    assert [row["code"] for row in progress] == ["P01", "P02"]
    assert progress[0]["step"]["key"] == "welcome"
    assert progress[0]["live"] is False
    assert progress[0]["last_seen_at"] is None


def test_the_json_actions_add_invalidate_and_refuse_bad_input(admin_client, engine, study_id):
    added = admin_post(admin_client, f"/api/admin/studies/{study_id}/participants", json={"count": 1})
    assert added.status_code == 201
    assert added.json()[0]["code"] == "P03"
    assert (
        admin_post(
            admin_client, f"/api/admin/studies/{study_id}/participants", json={"count": "1"}
        ).status_code
        == 422
    )
    _, practice = trials_done(engine, study_id)
    url = f"/api/admin/trials/{practice.id}/invalidate"
    assert admin_post(admin_client, url, json={"reason": ""}).status_code == 422
    done = admin_post(admin_client, url, json={"reason": "lost tracking"})
    assert done.status_code == 200
    assert done.json()["redo_steps"] == ["b1-practice-1"]
    settings = admin_post(
        admin_client, f"/api/admin/studies/{study_id}/settings", json={"trial_time_limit_s": 30}
    )
    assert settings.status_code == 422  # P01 has started


def test_the_json_withdraws_and_excludes_once(admin_client, engine, study_id):
    base = f"/api/admin/studies/{study_id}/participants"
    done = admin_post(admin_client, f"{base}/P01/withdraw", json={"reason": "moved away"})
    assert done.status_code == 200
    assert done.json()["status"] == "withdrawn"
    assert admin_post(admin_client, f"{base}/P01/exclude", json={}).status_code == 422  # left already
    assert (
        admin_post(admin_client, f"{base}/P02/exclude", json={"why": "x"}).status_code == 422
    )  # no such field
    assert participant(engine, study_id, "P02").status == "enrolled"
    (entry,) = load(engine, AuditEntry, action="participant.withdraw")
    assert entry.reason == "moved away"


def test_a_form_without_the_csrf_token_changes_nothing(admin_client, engine, study_id):
    response = admin_client.post(
        f"/admin/studies/{study_id}/participants", data={"count": "1"}, follow_redirects=False
    )
    assert response.status_code == 403
    assert len(load(engine, Participant, study_id=study_id)) == 2


def test_pages_need_a_login(database_url):
    from fastapi.testclient import TestClient

    from server.settings import Settings
    from server.webapp.app import create_app

    with TestClient(create_app(Settings(viewer=False, database_url=database_url))) as anonymous:
        for url in ("/admin/", "/admin/studies/new", "/admin/audit"):
            response = anonymous.get(url, follow_redirects=False)
            assert response.status_code == 303
            assert response.headers["location"].startswith("/admin/login")
        assert anonymous.get("/api/admin/studies").status_code == 401
