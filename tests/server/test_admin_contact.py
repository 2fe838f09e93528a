"""The consent page's contact as an admin setting (issue 18, item 16), through the
app: the admin pages warn while a study has none and its links do not open; the
study page's form sets it (audited as the experimenter), refuses bad input beside the
form with nothing changed, and the consent page then shows it. SQLite and PostgreSQL."""

from __future__ import annotations

import pytest
from sqlmodel import Session, select

from study.participants.enrolment import create_study
from study.storage.tables import AuditEntry, Participant, Study
from tests.lab import LAB_CONTACT
from tests.server.admin import admin_post
from tests.study.test_progress import SHORT, SYSTEMS


@pytest.fixture
def study_id(engine) -> int:
    """A study made without a contact (as the new-study form makes one)."""
    with Session(engine) as session:
        study, _ = create_study(session, SHORT, 1, known_systems=SYSTEMS, seed=3)
        assert study.id is not None
        return study.id


def stored(engine, study_id) -> tuple[str | None, list[AuditEntry], Participant]:
    with Session(engine) as session:
        study = session.get(Study, study_id)
        assert study is not None
        entries = list(session.exec(select(AuditEntry).where(AuditEntry.action == "study.contact")))
        found = session.exec(select(Participant).where(Participant.study_id == study_id)).one()
        return study.contact, entries, found


def test_without_a_contact_the_admin_pages_warn_and_the_link_does_not_open(admin_client, engine, study_id):
    study_page = admin_client.get(f"/admin/studies/{study_id}").text
    assert 'id="no-contact"' in study_page
    assert "links do not open yet" in study_page
    assert f'action="/admin/studies/{study_id}/contact"' in study_page
    assert "not open" in admin_client.get("/admin/").text
    assert "does not open yet" in admin_client.get(f"/admin/studies/{study_id}/participants/P01").text
    _, _, participant = stored(engine, study_id)
    link = admin_client.get(f"/p/{participant.token}")
    assert link.status_code == 200
    assert "This study is not open yet" in link.text
    assert "<form" not in link.text
    answer = admin_client.post(f"/api/p/{participant.token}/steps/welcome", json={})
    assert answer.status_code == 409
    assert "not open yet" in answer.json()["detail"]
    assert stored(engine, study_id)[2].step == 0


def test_the_contact_set_on_the_study_page_opens_the_links_and_the_consent_page_shows_it(
    admin_client, engine, study_id, experimenter
):
    response = admin_post(admin_client, f"/admin/studies/{study_id}/contact", data={"contact": LAB_CONTACT})
    assert response.status_code == 303
    page = admin_client.get(response.headers["location"]).text
    assert "links open" in page
    assert 'id="no-contact"' not in page
    contact, (entry,), participant = stored(engine, study_id)
    assert contact == LAB_CONTACT
    assert (entry.actor, entry.experimenter_id) == (experimenter.name, experimenter.id)
    assert (entry.before, entry.after) == ({"contact": None}, {"contact": LAB_CONTACT})
    assert admin_client.post(f"/api/p/{participant.token}/steps/welcome", json={}).status_code == 200
    consent = " ".join(admin_client.get(f"/p/{participant.token}").text.split())
    assert f"write to {LAB_CONTACT}, quoting your participant code, P01" in consent


def test_a_bad_contact_is_refused_beside_the_form_and_changes_nothing(admin_client, engine, study_id):
    for typed in (
        "   ",
        "x" * 301,
        "Dr A. Person\r\nroom 2",
        "\u2066a@lab.example",
        "Dr A. Person\u2028room 2",
    ):
        response = admin_post(admin_client, f"/admin/studies/{study_id}/contact", data={"contact": typed})
        assert response.status_code == 422, typed
        assert 'id="contact-error"' in response.text
        assert "contact:" in response.text
        assert 'aria-invalid="true" aria-describedby="contact-error"' in response.text
    contact, entries, _ = stored(engine, study_id)
    assert (contact, entries) == (None, [])


def test_the_contact_is_set_through_the_json_api_too(admin_client, engine, study_id):
    url = f"/api/admin/studies/{study_id}/contact"
    refused = admin_post(admin_client, url, json={"contact": "a\x00b"})
    assert refused.status_code == 422
    assert "U+0000" in refused.json()["detail"]
    assert admin_post(admin_client, url, json={"contact": LAB_CONTACT}).json() == {
        "id": study_id,
        "contact": LAB_CONTACT,
    }
    (listed,) = admin_client.get("/api/admin/studies").json()
    assert listed["contact"] == LAB_CONTACT
    assert len(stored(engine, study_id)[1]) == 1
