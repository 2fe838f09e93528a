"""`pointandgo export` and the zip download: the same bundle as study.export writes,
an audit entry for each export, a clear error for an unknown study (nothing written,
nothing audited), and the download streamed (no temporary file; a download stopped
part way is not audited, and its writer stops)."""

import io
import tempfile
import threading
import zipfile
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session, col, select
from typer.testing import CliRunner

from server.cli import app as cli
from server.settings import Settings
from server.webapp.app import create_app
from server.webapp.routes.admin import export as export_route
from study.export import BUNDLE_FILES, FILES, write_bundle
from study.export.bundle import AUDIT_ACTION
from study.storage.tables import AuditEntry, Experimenter
from tests.study.export_data import make_study

runner = CliRunner()
WRITER_STOPS_S = 5.0
"""A stopped writer ends at its next chunk, within 0.5 s: this leaves room for a busy machine [s]."""


@pytest.fixture
def study_id(engine):
    with Session(engine) as session:
        return make_study(session).study.id


def audit_entries(engine):
    with Session(engine) as session:
        return session.exec(select(AuditEntry).where(col(AuditEntry.action) == AUDIT_ACTION)).all()


def export(database_url, *args):
    return runner.invoke(cli, ["export", *args], env={"POINTANDGO_DATABASE_URL": database_url})


def reference_bundle(engine, study_id, folder):
    with Session(engine) as session:
        write_bundle(session, study_id, folder)
    return folder


def temporary_zips():
    return set(Path(tempfile.gettempdir()).glob("pointandgo-export-*.zip"))


def test_the_command_writes_the_bundle_and_audits_it(engine, database_url, study_id, tmp_path):
    out = tmp_path / "export"
    result = export(database_url, "--study", str(study_id), "--out", str(out))
    assert result.exit_code == 0, result.output
    assert f"study {study_id} exported to {out}" in result.stdout
    assert sorted(p.name for p in out.iterdir()) == sorted(BUNDLE_FILES)
    reference = reference_bundle(engine, study_id, tmp_path / "reference")
    for file in FILES:
        assert (out / file).read_bytes() == (reference / file).read_bytes(), file
    (entry,) = audit_entries(engine)
    assert entry.actor.startswith("cli:")
    assert (entry.study_id, entry.after["via"]) == (study_id, "cli")
    assert entry.after["rows"]["trials.csv"] == len((out / "trials.csv").read_text().splitlines()) - 1


def test_the_command_refuses_an_unknown_study_in_one_line_and_writes_nothing(
    engine, database_url, study_id, tmp_path
):
    out = tmp_path / "export"
    result = export(database_url, "--study", "999", "--out", str(out))
    assert result.exit_code == 2
    assert result.stderr.strip() == f"error: no study has id 999; the studies: {study_id}"
    assert not out.exists()
    assert audit_entries(engine) == []


def test_the_command_refuses_a_folder_that_is_not_empty(engine, database_url, study_id, tmp_path):
    (tmp_path / "export").mkdir()
    (tmp_path / "export" / "mine.txt").write_text("keep")
    result = export(database_url, "--study", str(study_id), "--out", str(tmp_path / "export"))
    assert result.exit_code == 2
    assert "not an empty folder" in result.stderr
    assert [p.name for p in (tmp_path / "export").iterdir()] == ["mine.txt"]
    assert audit_entries(engine) == []


def test_the_download_is_a_zip_of_the_same_files_streamed_in_chunks_and_audited(
    engine, study_id, admin_client, experimenter, tmp_path, monkeypatch
):
    monkeypatch.setattr(export_route, "CHUNK_BYTES", 4096)  # many chunks, a few queued
    monkeypatch.setattr(export_route, "QUEUED_CHUNKS", 2)
    before = temporary_zips()
    response = admin_client.get(f"/admin/studies/{study_id}/export.zip")
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "application/zip"
    assert response.headers["content-disposition"].startswith("attachment; filename=")
    assert response.headers["cache-control"] == "no-store"
    reference = reference_bundle(engine, study_id, tmp_path / "reference")
    with zipfile.ZipFile(io.BytesIO(response.content)) as archive:
        folder = f"study-{study_id}"
        assert sorted(archive.namelist()) == sorted(f"{folder}/{name}" for name in BUNDLE_FILES)
        for file in FILES:
            assert archive.read(f"{folder}/{file}") == (reference / file).read_bytes(), file
    (entry,) = audit_entries(engine)
    assert (entry.actor, entry.experimenter_id, entry.study_id) == (
        experimenter.name,
        experimenter.id,
        study_id,
    )
    assert entry.after["via"] == "download"
    assert temporary_zips() == before, "no temporary file"


def test_a_download_stopped_part_way_stops_its_writer_and_is_not_audited(
    engine, study_id, experimenter, monkeypatch
):
    monkeypatch.setattr(export_route, "CHUNK_BYTES", 1024)
    monkeypatch.setattr(export_route, "QUEUED_CHUNKS", 1)
    sink = export_route._ChunkQueue()
    with Session(engine) as session:
        account = session.get(Experimenter, experimenter.id)
        session.expunge(account)
    writer = threading.Thread(target=export_route._write, args=(engine, study_id, account, sink))
    writer.start()
    chunks = export_route._chunks(sink)
    assert next(chunks).startswith(b"PK")  # the zip's first bytes went out
    chunks.close()  # the browser went away
    writer.join(timeout=WRITER_STOPS_S)
    assert not writer.is_alive()
    assert audit_entries(engine) == []


def test_a_stopped_download_may_be_ended_in_the_writers_own_thread(
    engine, study_id, experimenter, monkeypatch, caplog
):
    """The response's iterator of a download the browser left is ended wherever Python
    finalizes it: by the garbage collector, that can be in any thread, the writer's own
    too. Here it is ended from the writer's thread, at the writer's second chunk: the
    writer stops, nothing is audited, and nothing goes wrong (no "cannot join current
    thread", in what the ending raises or in the log)."""
    monkeypatch.setattr(export_route, "CHUNK_BYTES", 1024)
    monkeypatch.setattr(export_route, "QUEUED_CHUNKS", 1)
    sink = export_route._ChunkQueue()
    ended_in_writer: list[BaseException | None] = []
    hand_on = export_route._ChunkQueue._hand_on

    def hand_on_then_end(queue, item):
        if queue is sink and not ended_in_writer and sink.chunks.full():
            try:
                chunks.close()  # as the garbage collector would, in this thread
                ended_in_writer.append(None)
            except BaseException as error:
                ended_in_writer.append(error)
        return hand_on(queue, item)

    monkeypatch.setattr(export_route._ChunkQueue, "_hand_on", hand_on_then_end)
    with Session(engine) as session:
        account = session.get(Experimenter, experimenter.id)
        session.expunge(account)
    writer = threading.Thread(target=export_route._write, args=(engine, study_id, account, sink))
    chunks = export_route._chunks(sink)
    writer.start()
    with caplog.at_level("WARNING"):
        assert next(chunks).startswith(b"PK")
        writer.join(timeout=WRITER_STOPS_S)

    assert ended_in_writer == [None]
    assert not writer.is_alive()
    assert audit_entries(engine) == []
    assert not [r for r in caplog.records if r.levelname in ("WARNING", "ERROR")]


def test_the_download_of_an_unknown_study_is_not_found_and_not_audited(engine, study_id, admin_client):
    response = admin_client.get("/admin/studies/999/export.zip")
    assert response.status_code == 404
    assert "no study has id 999" in response.text
    assert audit_entries(engine) == []


def test_the_download_needs_a_login(database_url, study_id):
    with TestClient(create_app(Settings(viewer=False, database_url=database_url))) as anonymous:
        response = anonymous.get(f"/admin/studies/{study_id}/export.zip", follow_redirects=False)
    assert response.status_code == 303
    assert response.headers["location"].startswith("/admin/login?next=")
