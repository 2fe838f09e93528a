"""The audit log's page and JSON: every experimenter's action, newest first, paged,
for one study or all. Read-only: no route here (nor anywhere in the app) changes or
deletes an entry, and the database's triggers refuse to."""

from __future__ import annotations

import re
from datetime import UTC, datetime
from typing import Annotated, Any

from fastapi import HTTPException, Query, Request, status
from fastapi.responses import Response
from sqlmodel import col, select

from server.webapp.deps import DatabaseDep
from server.webapp.routes.admin.forms import page
from server.webapp.routes.admin.ids import MAX_ID
from server.webapp.security import admin_router
from study.accounts.audit import entries
from study.storage.tables import AuditEntry, Study

router = admin_router(tags=["admin: audit"])

PAGE_SIZE = 50
"""Entries on one page of the audit log."""
MAX_PAGE = 100_000

PageNumber = Annotated[int, Query(ge=1, le=MAX_PAGE)]
StudyFilter = Annotated[str, Query(max_length=20)]
"""A study's id, or blank for every study (the page's select sends "" for every study)."""


def _study_id(text: str) -> int | None:
    if not text.strip():
        return None
    digits = text.strip()
    if not (digits.isascii() and digits.isdigit()) or not 1 <= int(digits) <= MAX_ID:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            f"study: a study's id (1 to {MAX_ID}), or blank for every study",
        )
    return int(digits)


def _public(entry: AuditEntry) -> dict[str, Any]:
    return {
        "id": entry.id,
        "at": entry.at.isoformat(),
        "actor": entry.actor,
        "experimenter_id": entry.experimenter_id,
        "action": entry.action,
        "study_id": entry.study_id,
        "participant_id": entry.participant_id,
        "participant_code": entry.participant_code,
        "trial_id": entry.trial_id,
        "before": entry.before,
        "after": entry.after,
        "reason": entry.reason,
    }


ISO_MOMENT = re.compile(r"^\d{4}-\d{2}-\d{2}T\d{2}:\d{2}")


def changes(before: dict[str, Any] | None, after: dict[str, Any] | None) -> list[dict[str, str | None]]:
    """An entry's values as the page shows them: one row per key, ``before`` and
    ``after`` in words (None where the entry has no such value). A key whose value
    stayed the same is left out; so is one stored only before, as null."""
    was, now = before or {}, after or {}
    rows: list[dict[str, str | None]] = []
    for key in [*now, *(key for key in was if key not in now)]:
        if key in was and key in now and was[key] == now[key]:
            continue
        if key not in now and was[key] is None:
            continue
        rows.append(
            {
                "key": key,
                "before": shown_value(was[key]) if key in was else None,
                "after": shown_value(now[key]) if key in now else None,
            }
        )
    return rows


def shown_value(value: Any, *, nested: bool = False) -> str:
    """A stored JSON value in words: moments as the pages show them (UTC, to the
    second), lists joined, objects as ``key: value`` pairs."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        text = repr(value)
        return text.removesuffix(".0")
    if isinstance(value, str):
        return _moment(value) if ISO_MOMENT.match(value) else value
    if isinstance(value, list):
        inner = ", ".join(shown_value(item, nested=True) for item in value)
        return f"[{inner}]" if nested else inner or "none"
    if isinstance(value, dict):
        inner = ", ".join(f"{key}: {shown_value(item, nested=True)}" for key, item in value.items())
        return f"{{{inner}}}" if nested else inner or "none"
    return str(value)


def _moment(text: str) -> str:
    try:
        moment = datetime.fromisoformat(text)
    except ValueError:
        return text
    if moment.tzinfo is not None:
        moment = moment.astimezone(UTC)
    return f"{moment:%Y-%m-%d %H:%M:%S} UTC"


def _page_of(session: Any, study: int | None, number: int) -> tuple[list[AuditEntry], bool]:
    """The entries of page ``number`` and whether there is a page after it."""
    found = entries(session, study_id=study, limit=PAGE_SIZE + 1, offset=(number - 1) * PAGE_SIZE)
    return found[:PAGE_SIZE], len(found) > PAGE_SIZE


@router.get("/admin/audit", include_in_schema=False)
def audit_page(
    request: Request,
    session: DatabaseDep,
    study: StudyFilter = "",
    page_number: Annotated[int, Query(alias="page", ge=1, le=MAX_PAGE)] = 1,
) -> Response:
    """The audit log, newest first, ``PAGE_SIZE`` entries a page; ``study`` filters."""
    study_id = _study_id(study)
    shown, more = _page_of(session, study_id, page_number)
    studies = session.exec(select(Study.id, Study.name).order_by(col(Study.id))).all()
    rows = [{**_public(entry), "changes": changes(entry.before, entry.after)} for entry in shown]
    context = {"entries": rows, "studies": studies, "study": study_id, "page": page_number, "more": more}
    return page(request, "admin/audit.html", context)


@router.get("/api/admin/audit")
def audit_api(
    session: DatabaseDep,
    study: StudyFilter = "",
    page_number: Annotated[int, Query(alias="page", ge=1, le=MAX_PAGE)] = 1,
) -> dict[str, Any]:
    """One page of the audit log (newest first) and whether another follows."""
    study_id = _study_id(study)
    shown, more = _page_of(session, study_id, page_number)
    return {"page": page_number, "more": more, "entries": [_public(entry) for entry in shown]}
