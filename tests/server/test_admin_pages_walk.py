"""What the experimenter's walk in a real browser found on the admin pages
(/work/coord/findings-G.md, items 3, 5, 9, 10 and 11), each as the page shows it: a
refused setting is said with the field's label and valid range and its field marked; a
refused invalidation is said at the top when its trial has no form; a participant whose
data were deleted has no link to hand out; the audit log shows what changed in words. On
SQLite only (tests/databases.py ``ON_SQLITE``)."""

from __future__ import annotations

import re

import pytest
from sqlmodel import Session, select

from server.webapp.routes.admin.audit import changes, shown_value
from study.participants.enrolment import create_study
from study.storage.tables import Participant, Study, Trial
from tests.databases import ON_SQLITE
from tests.lab import LAB_CONTACT
from tests.server.admin import admin_post
from tests.server.test_admin_pages import followed, load, participant, trials_done
from tests.study.test_progress import SHORT, SYSTEMS, walk_to

pytestmark = ON_SQLITE


@pytest.fixture
def study_id(engine) -> int:
    with Session(engine) as session:
        study, _ = create_study(session, SHORT, 2, contact=LAB_CONTACT, known_systems=SYSTEMS, seed=3)
        assert study.id is not None
        return study.id


def settings_form(engine, study_id, **typed) -> dict[str, str]:
    (study,) = load(engine, Study, id=study_id)
    return {key: str(value) for key, value in study.settings.items() if key != "start_noise"} | typed


def input_tag(html: str, field_id: str) -> str:
    (tag,) = re.findall(rf'<input[^>]*id="{field_id}"[^>]*>', html, flags=re.S)
    return tag


# ---- item 3: a refused setting ----


@pytest.mark.parametrize(
    ("key", "typed", "said"),
    [
        ("pause_threshold_s", "-1", "Pause threshold [s]: a number above 0 and below the trial time limit"),
        ("angular_speed_rad_s", "5", "Angular speed cap [rad/s]: a number above 0 and at most 1.22, got 5."),
        ("alpha_deg", "0", "Rotation reach alpha [°]: a number above 0 and at most 90, got 0."),
        ("linear_speed_m_s", "100", "Pinch speed cap [m/s]: a number above 0 and at most 0.5, got 100."),
        ("trial_time_limit_s", "abc", "Trial time limit [s]: a number, got 'abc'."),
    ],
)
def test_a_refused_setting_is_said_with_its_label_and_range_and_its_field_is_marked(
    admin_client, engine, study_id, key, typed, said
):
    (before,) = load(engine, Study, id=study_id)
    form = settings_form(engine, study_id, **{key: typed})
    response = admin_post(admin_client, f"/admin/studies/{study_id}/settings", data=form)
    assert response.status_code == 422
    (error,) = re.findall(r'role="alert" id="settings-error">(.*?)</p>', response.text, re.S)
    assert said in error.replace("&#39;", "'")
    assert key not in error  # the label, not the internal key
    assert "Input should" not in error
    marked = input_tag(response.text, f"s-{key}")
    assert 'aria-invalid="true"' in marked
    assert "autofocus" in marked
    for other in form:
        if other not in (key, "task_order"):
            assert "aria-invalid" not in input_tag(response.text, f"s-{other}")
    (after,) = load(engine, Study, id=study_id)
    assert after.settings == before.settings


def test_a_pause_longer_than_the_trial_marks_the_pause_field(admin_client, engine, study_id):
    form = settings_form(engine, study_id, trial_time_limit_s="8", pause_threshold_s="1000")
    response = admin_post(admin_client, f"/admin/studies/{study_id}/settings", data=form)
    assert response.status_code == 422
    said = "Pause threshold [s]: a number above 0 and below the trial time limit (8 s), got 1000."
    assert said in response.text
    assert 'aria-invalid="true"' in input_tag(response.text, "s-pause_threshold_s")
    assert "aria-invalid" not in input_tag(response.text, "s-trial_time_limit_s")


def test_two_refused_settings_are_both_said_and_the_first_is_focused(admin_client, engine, study_id):
    form = settings_form(engine, study_id, alpha_deg="abc", trial_time_limit_s="x")
    response = admin_post(admin_client, f"/admin/studies/{study_id}/settings", data=form)
    assert "Rotation reach alpha [°]: a number, got" in response.text
    assert "Trial time limit [s]: a number, got" in response.text
    assert response.text.count("autofocus") == 1
    assert "autofocus" in input_tag(response.text, "s-alpha_deg")


def test_the_json_api_names_the_settings_key(admin_client, engine, study_id):
    url = f"/api/admin/studies/{study_id}/settings"
    answer = admin_post(admin_client, url, json={"linear_speed_m_s": 100})
    assert answer.status_code == 422
    assert answer.json()["detail"] == "linear_speed_m_s: a number above 0 and at most 0.5, got 100"


# ---- item 5: the mapping's error names the field once ----


def test_a_mapping_that_is_not_json_says_mapping_once(admin_client, engine, study_id):
    url = f"/admin/studies/{study_id}/participants/P01/input-settings"
    response = admin_post(admin_client, url, data={"dead_zone": "0.1", "speed_scale": "1", "mapping": "{x"})
    assert response.status_code == 422
    (error,) = re.findall(r'id="input-error">(.*?)</p>', response.text, re.S)
    assert error.startswith("mapping: Invalid JSON")
    assert error.count("mapping") == 1


# ---- item 9: a refused invalidation is said ----


def test_invalidating_a_trial_twice_says_why_at_the_top(admin_client, engine, study_id):
    _, practice = trials_done(engine, study_id)
    url = f"/admin/trials/{practice.id}/invalidate"
    followed(admin_client, admin_post(admin_client, url, data={"reason": "the arm stalled"}))
    again = admin_post(admin_client, url, data={"reason": "the arm stalled"})  # the form resent
    assert again.status_code == 422
    (error,) = re.findall(r'<p class="errors" role="alert" id="page-error">(.*?)</p>', again.text, re.S)
    assert f"Trial {practice.id} was not marked invalid" in error
    assert "marked invalid already (the arm stalled)" in error
    assert again.text.index("page-error") < again.text.index('id="link"')  # at the top


def test_invalidating_a_free_practice_says_why_at_the_top(admin_client, engine, study_id):
    free, _ = trials_done(engine, study_id)
    refused = admin_post(admin_client, f"/admin/trials/{free.id}/invalidate", data={"reason": "a fault"})
    assert refused.status_code == 422
    assert 'id="page-error"' in refused.text
    assert "only a finished" in refused.text
    assert load(engine, Trial, id=free.id)[0].outcome == "abandoned"


# ---- item 10: a participant whose data were deleted ----


def test_a_participant_whose_data_were_deleted_has_no_link_to_hand_out(admin_client, engine, study_id):
    token = participant(engine, study_id).token
    url = f"/admin/studies/{study_id}/participants/P01"
    followed(admin_client, admin_post(admin_client, f"{url}/delete-data", data={"confirm_code": "P01"}))
    page = admin_client.get(url)
    assert token not in page.text
    assert "data-copy" not in page.text
    assert "<svg" not in page.text
    assert "their link now answers as a link nobody has" in page.text


def test_a_withdrawn_participants_link_is_said_to_answer_as_no_link(admin_client, engine, study_id):
    url = f"/admin/studies/{study_id}/participants/P01"
    followed(admin_client, admin_post(admin_client, f"{url}/withdraw", data={"confirm": "yes"}))
    page = admin_client.get(url)
    assert "They are withdrawn: their link now answers as a link nobody has" in page.text


# ---- item 11: the audit log in words ----


def test_changes_list_only_the_keys_that_changed():
    assert changes({"dead_zone": 0.1, "speed_scale": 1.0}, {"dead_zone": 0.2, "speed_scale": 1.0}) == [
        {"key": "dead_zone", "before": "0.1", "after": "0.2"}
    ]
    assert changes(None, {"code": "P01", "system_order": ["png", "cartesian"]}) == [
        {"key": "code", "before": None, "after": "P01"},
        {"key": "system_order", "before": None, "after": "png, cartesian"},
    ]
    assert changes({"outcome": "timeout", "outcome_reason": None}, {"outcome": "invalidated"}) == [
        {"key": "outcome", "before": "timeout", "after": "invalidated"}
    ]
    assert changes({"status": "enrolled"}, {}) == [{"key": "status", "before": "enrolled", "after": None}]
    assert changes(None, None) == []


@pytest.mark.parametrize(
    ("value", "words"),
    [
        ("2026-12-16T11:22:00.189087+00:00", "2026-12-16 11:22:00 UTC"),
        ("2026-12-16T12:22:00+01:00", "2026-12-16 11:22:00 UTC"),  # shown in UTC, as every page does
        ("2026-12-16T11:25:05Z", "2026-12-16 11:25:05 UTC"),
        (300.0, "300"),
        (0.1, "0.1"),
        (True, "true"),
        (None, "none"),
        ([], "none"),
        ({"trials": 2, "notes": 0}, "trials: 2, notes: 0"),
        ({"axes": {"x": [0, 1]}}, "axes: {x: [0, 1]}"),
        ("a note's text", "a note's text"),
    ],
)
def test_a_stored_value_is_shown_in_words(value, words):
    assert shown_value(value) == words


def test_the_audit_log_shows_before_and_after_of_the_changed_keys(admin_client, engine, study_id):
    form = settings_form(engine, study_id, linear_speed_m_s="0.3")
    followed(admin_client, admin_post(admin_client, f"/admin/studies/{study_id}/settings", data=form))
    url = f"/admin/studies/{study_id}/participants/P01"
    followed(admin_client, admin_post(admin_client, f"{url}/delete-data", data={"confirm_code": "P01"}))
    page = admin_client.get("/admin/audit")
    text = re.sub(r"\s+", " ", page.text)
    assert "<code>linear_speed_m_s</code>: 0.1 → 0.3" in text
    assert "<code>status</code>: enrolled → withdrawn" in text
    assert re.search(r"<code>data_deleted_at</code>: none → \d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC", text)
    assert "<pre" not in page.text


def test_a_moment_in_the_audit_log_is_shown_as_the_pages_show_it(admin_client, engine, study_id):
    with Session(engine) as session:
        first = session.exec(select(Participant).where(Participant.code == "P01")).one()
        walk_to(session, first, "consent")
    url = f"/admin/studies/{study_id}/participants/P01"
    followed(admin_client, admin_post(admin_client, f"{url}/delete-data", data={"confirm_code": "P01"}))
    page = admin_client.get("/admin/audit")
    shown = re.sub(r'<time datetime="[^"]*">', "<time>", page.text)  # the machine-readable attribute
    assert not re.search(r"\d{4}-\d\d-\d\dT\d\d:\d\d", shown)
