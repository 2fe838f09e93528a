"""The experimenters' side: login, studies, participants, the audit log, spectating a
live trial, replaying a recorded one, the export and the results.

Every route here but the login page is behind ``server.webapp.security.admin_router``:
a logged-in experimenter, and a CSRF token on every state-changing request
(``tests/server/test_admin_access.py`` enumerates the app's routes to hold it).
"""

from fastapi import APIRouter

from server.webapp.routes.admin import audit, export, live, login, participants, replay, results, studies

router = APIRouter()
for module in (login, studies, participants, audit, live, replay, export, results):
    router.include_router(module.router)
