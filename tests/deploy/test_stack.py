"""The stack comes up from docker-compose.yml: every service healthy, the schema migrated
once (by the migrate service, before any instance started) and at the newest revision."""

from datetime import datetime

from tests.deploy.stack import Stack


def _moment(text: str) -> datetime:
    """Docker's time stamps, in nanoseconds, to what datetime reads (microseconds)."""
    seconds, _, fraction = text.rstrip("Z").partition(".")
    return datetime.fromisoformat(f"{seconds}.{(fraction + '000000')[:6]}")


def test_every_service_is_healthy_after_the_migrations_ran_once(stack: Stack):
    (migration,) = stack.containers("migrate", stopped=True)
    migrated = stack.inspect(migration)["State"]
    assert (migrated["Status"], migrated["ExitCode"]) == ("exited", 0)
    for app in stack.containers("app"):
        started = stack.inspect(app)["State"]
        assert started["Health"]["Status"] == "healthy"
        assert _moment(migrated["FinishedAt"]) < _moment(started["StartedAt"]), "the app waited for them"
    (db,) = stack.containers("db")
    assert stack.inspect(db)["State"]["Health"]["Status"] == "healthy"
    (proxy,) = stack.containers("proxy")
    assert stack.inspect(proxy)["State"]["Status"] == "running"

    said = stack.logs(migration).strip().splitlines()[-1]
    assert said.endswith("(head)"), said
    (revision,) = said.split()[:1]
    assert stack.psql("SELECT version_num FROM alembic_version") == [[revision]]
    assert stack.exec("app", "pointandgo", "db", "current").strip() == said
