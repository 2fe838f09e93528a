"""Alembic's migrations of the study database: the only way its schema changes.

Run them with ``pointandgo db upgrade`` (or ``study.storage.database.upgrade``); add one with
``pointandgo db revision`` (docs/database.md).
"""
