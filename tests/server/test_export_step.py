"""participants.csv's ``step`` is the "Step n of N" the participant's page shows, and
the experimenter's (issue 18, item 17), on the paper's user study's real plan: also
while a step queued again after an invalid trial comes first, where the plan's place
and the page's differ. SQLite and PostgreSQL."""

from __future__ import annotations

import re

from sqlmodel import Session, col, select

from controllers import SYSTEM_NAMES
from study.export import frames
from study.participants.enrolment import create_study
from study.participants.invalidation import invalidate_trial
from study.participants.progress import current_step, participant_plan
from study.storage.tables import Trial
from tests.lab import LAB_CONTACT
from tests.study.test_progress import walk_to

ADMIN_ROW = re.compile(r">P01</a>.*?<td class=\"num\">(\d+) of (\d+)</td>", re.S)


def shown_steps(client, session, token: str, study_id: int) -> list[str]:
    """ "n of N" on the participant's page, the study's admin page and in participants.csv."""
    page = re.search(r"Step (\d+) of (\d+)", client.get(f"/p/{token}").text)
    admin = ADMIN_ROW.search(client.get(f"/admin/studies/{study_id}").text)
    assert page is not None
    assert admin is not None
    (row,) = frames(session, study_id)["participants"].itertuples()
    return [" of ".join(page.groups()), " of ".join(admin.groups()), f"{row.step} of {row.steps}"]


def test_the_exports_step_is_the_pages_step_also_while_a_step_runs_again(admin_client, engine):
    with Session(engine) as session:
        study, (participant,) = create_study(
            session, "paper-user-study", 1, contact=LAB_CONTACT, known_systems=SYSTEM_NAMES, seed=4
        )
        assert study.id is not None
        walk_to(session, participant, "b1-trial-2")
        # welcome, consent, about you, joystick, tutorial, practice, trial 1: the 8th step
        total = len(participant_plan(session, participant))
        assert shown_steps(admin_client, session, participant.token, study.id) == [f"8 of {total}"] * 3
        first = session.exec(
            select(Trial).where(
                col(Trial.participant_id) == participant.id, col(Trial.step_key) == "b1-trial-1"
            )
        ).one()
        invalidate_trial(session, first.id, "the participant was called away", actor="cli:tester")
        session.expire_all()
        assert current_step(session, participant).key == "b1-trial-1"
        assert shown_steps(admin_client, session, participant.token, study.id) == [f"7 of {total}"] * 3
