"""The experimenters' side: login, studies, a study's page and its changes (settings,
the consent page's contact, enrolling, closing), participants and theirs (input settings, leaving, notes,
invalidating a trial), progress, the audit log, spectating a live trial, the live
sessions' health, replaying a recorded one, the export and the results.

Every route here but the login page is behind ``server.webapp.security.admin_router``:
a logged-in experimenter, and a CSRF token on every state-changing request
(``tests/server/test_admin_access.py`` enumerates the app's routes to hold it).
"""

from fastapi import APIRouter

from server.webapp.routes.admin import (
    audit,
    closing,
    contact,
    enrolling,
    export,
    health,
    input_settings,
    invalidation,
    leaving,
    live,
    login,
    notes,
    participant_page,
    progress,
    replay,
    results,
    studies,
    study_page,
    study_settings,
)

router = APIRouter()
# The studies list comes before a study's page: /admin/studies/new is no study id.
for module in (
    login,
    studies,
    study_page,
    study_settings,
    contact,
    enrolling,
    closing,
    progress,
    participant_page,
    input_settings,
    leaving,
    notes,
    invalidation,
    audit,
    live,
    health,
    replay,
    export,
    results,
):
    router.include_router(module.router)
