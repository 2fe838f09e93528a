"""A backup as docs/deployment.md has it: pg_dump of the study database, restored with psql
into a new database (the documented commands, with another database's name), exports the
same study, file for file."""

import json

from tests.deploy.conftest import Visit
from tests.deploy.stack import DB_NAME, DB_USER, Stack

RESTORED = "restored"
READ_CSV_FILES = (
    "import json, pathlib, sys; print(json.dumps({p.name: p.read_text()"
    " for p in sorted(pathlib.Path(sys.argv[1]).glob('*.csv'))}))"
)


def _export(stack: Stack, study: int, database: str) -> dict[str, str]:
    """The study's export bundle's CSV files, written by `pointandgo export` in the app's
    container from ``database``."""
    configured = stack.exec("app", "printenv", "POINTANDGO_DATABASE_URL").strip()
    url = configured.rsplit("/", 1)[0] + f"/{database}"
    folder = f"/tmp/export-{database}"
    stack.exec(
        "app",
        "pointandgo",
        "export",
        "--study",
        str(study),
        "--out",
        folder,
        environment={"POINTANDGO_DATABASE_URL": url},
    )
    return json.loads(stack.exec("app", "python3", "-c", READ_CSV_FILES, folder))


def test_a_dump_restored_into_a_new_database_exports_the_same_study(stack: Stack, visit: Visit):
    dump = stack.exec("db", "pg_dump", "--username", DB_USER, "--no-owner", DB_NAME)
    stack.exec("db", "createdb", "--username", DB_USER, RESTORED)
    stack.exec(
        "db",
        "psql",
        "--username",
        DB_USER,
        "--dbname",
        RESTORED,
        "--quiet",
        "-v",
        "ON_ERROR_STOP=1",
        input_text=dump,
    )
    original, restored = _export(stack, visit.study, DB_NAME), _export(stack, visit.study, RESTORED)
    assert {"participants.csv", "trials.csv", "ticks.csv"} <= set(original)
    assert len(original["ticks.csv"].splitlines()) > 1, "the bot's trials' ticks are in it"
    assert restored == original
