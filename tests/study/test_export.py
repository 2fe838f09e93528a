"""The export bundle of a study made through the real flow: every file against the
codebook, every value against what was stored, times in UTC, the files read back by
pandas with the codebook's types, and ticks.csv against the decoded log."""

import ast
import csv
import io
import json
import re
import zipfile
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sqlmodel import Session, col, select

import controllers
import scenes
from controllers.scl.model import TRAINED_TASKS, load_task_model
from controllers.scl.system import SCENE_WEIGHTS
from controllers.stick_after_switch import BEHAVIOURS, STICK_AFTER_SWITCH
from study.export import (
    BUNDLE_FILES,
    CODEBOOK,
    FILES,
    ExportError,
    frames,
    read_csv,
    study_trials,
    tick_frames,
    write_bundle,
    write_zip,
)
from study.export.codebook import (
    BUTTONS,
    IDENTITY_KEYS,
    PROGRESS_KEYS,
    SCL_WEIGHT_TASKS,
    STICK_BEHAVIOURS,
    names_of,
)
from study.export.csv_files import PANDAS_DTYPES, dtype_of
from study.metrics import METRICS_VERSION, trial_metrics
from study.participants.data_deletion import delete_data
from study.participants.enrolment import create_study, enrol_many
from study.participants.invalidation import invalidate_trial
from study.participants.progress import complete_step, current_step, finish_trial, start_trial
from study.protocol.presets import CONTROL_MODES, Preset, load_preset
from study.storage.database import make_engine
from study.storage.tables import Participant, Ranking, Response, TickBatch, Trial, TrialEvent
from study.ticklog import records_of
from tests.lab import LAB_CONTACT
from tests.study.export_data import do_step, make_study, moving_records, store_log

ISO_UTC = re.compile(r"^\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}Z$")
UNIT_SUFFIXES = {"_m_s": "m/s", "_rad_s": "rad/s", "_deg": "deg", "_rad": "rad", "_m": "m", "_s": "s"}
"""A name that ends so carries its unit (STYLE.md); the codebook must say the same."""
TASKS_DIR = Path(__file__).parents[2] / "scenes" / "tasks"


@pytest.fixture(scope="module")
def session(module_database_url):
    """A session on the module's database (one per backend), whose study and bundle
    the tests share: they only read them. A test that changes the study has its own
    (``own_session``, ``own_made``)."""
    engine = make_engine(module_database_url)
    with Session(engine) as session:
        yield session
    engine.dispose()


@pytest.fixture(scope="module")
def made(session):
    return make_study(session)


@pytest.fixture(scope="module")
def bundle(session, made, tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "bundle"
    write_bundle(session, made.study.id, out)
    return out


@pytest.fixture
def own_session(engine):
    with Session(engine) as session:
        yield session


@pytest.fixture
def own_made(own_session):
    return make_study(own_session)


@pytest.fixture
def exports(tmp_path):
    """An empty folder of the test's for exports."""
    folder = tmp_path / "exports"
    folder.mkdir()
    return folder


def header_of(path):
    with open(path, encoding="utf-8", newline="") as stream:
        return next(csv.reader(stream))


def rows_of(path):
    with open(path, encoding="utf-8", newline="") as stream:
        return list(csv.DictReader(stream))


def by_trial(frame):
    return {int(row["trial_id"]): row for _, row in frame.iterrows()}


# The files and the codebook


def test_the_bundle_has_every_file_and_each_csv_exactly_the_codebooks_columns(bundle):
    assert sorted(p.name for p in bundle.iterdir()) == sorted(BUNDLE_FILES)
    written = set()
    for file in FILES:
        header = header_of(bundle / file)
        assert header == names_of(file), file
        assert len(set(header)) == len(header), f"{file} repeats a column"
        written |= {(file, name) for name in header}
    listed = {(row["file"], row["column"]) for row in rows_of(bundle / "codebook.csv")}
    assert listed == written, "every column written is in codebook.csv, and every codebook row is written"


def test_codebook_csv_says_meaning_type_and_unit_of_every_column(bundle):
    rows = rows_of(bundle / "codebook.csv")
    assert len(rows) == len(CODEBOOK)
    for row in rows:
        assert row["meaning"].strip(), row
        assert row["type"] in PANDAS_DTYPES, row
        suffix = next((s for s in UNIT_SUFFIXES if row["column"].endswith(s)), None)
        if suffix is not None:
            assert row["unit"] == UNIT_SUFFIXES[suffix], row


def test_the_codebook_knows_every_button_mode_and_progress_key_there_is():
    assert BUTTONS == controllers.BUTTONS
    assert CONTROL_MODES == controllers.MODES
    reported = set()
    for path in TASKS_DIR.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.keyword) and node.arg == "progress" and isinstance(node.value, ast.Dict):
                reported |= {key.value for key in node.value.keys if isinstance(key, ast.Constant)}
    tasks = {c.allowed for c in CODEBOOK if c.name == "task"}
    assert {tuple(allowed.split(" | ")) for allowed in tasks} == {scenes.SCENE_NAMES}
    assert reported, "the tasks' progress dicts were found"
    assert reported == {key for key, *_ in PROGRESS_KEYS}


# Values against what was stored


def test_trials_csv_has_one_row_per_stored_trial_with_its_real_system_and_metrics(session, made, bundle):
    trials = read_csv(bundle / "trials.csv", "trials.csv")
    stored = session.exec(select(Trial)).all()
    assert sorted(trials["trial_id"]) == sorted(trial.id for trial in stored)
    rows = by_trial(trials)
    codes = {p.id: p.code for p in made.participants}
    for trial in stored:
        row = rows[trial.id]
        assert row["participant"] == codes[trial.participant_id]
        assert row["system"] == trial.system
        assert row["system"] in ("png", "cartesian")
        assert (row["task"], row["kind"], row["step_key"], row["outcome"]) == (
            trial.task,
            trial.kind,
            trial.step_key,
            trial.outcome,
        )
        assert (row["block"], row["index"], row["attempt"], row["seed"]) == (
            trial.block,
            trial.index,
            trial.attempt,
            trial.seed,
        )
        assert row["ticks_logged"] == len(made.logs[trial.id])
        assert row["modes"] == ";".join(trial.modes)
        assert json.loads(row["scene_options"]) == trial.scene_options
        assert row["alpha_rad"] == trial.settings["alpha_rad"]
        assert bool(row["start_noise"]) == trial.settings["start_noise"]
        assert not row["guide_arrows"], "a study trial's view draws no guide arrows"
        if trial.completion_time_s is None:
            assert pd.isna(row["completion_time_s"])
            assert pd.isna(row["mode_switches"])
            continue
        assert row["completion_time_s"] == trial.completion_time_s
        assert (row["mode_switches"], row["pauses"], row["ticks"]) == (
            trial.mode_switches,
            trial.pauses,
            trial.ticks,
        )
        assert row["path_length_m"] == trial.path_length_m
        for mode in CONTROL_MODES:
            assert row[f"time_in_{mode}_s"] == trial.time_in_mode_s.get(mode, 0.0)
        assert row["pause_threshold_s"] == trial.pause_threshold_s == trial.settings["pause_threshold_s"]


def test_the_interrupted_attempt_and_its_rerun_are_both_rows(bundle):
    trials = read_csv(bundle / "trials.csv", "trials.csv")
    rerun = trials[(trials["participant"] == "P02") & (trials["step_key"] == "b1-trial-1")]
    assert list(rerun["attempt"]) == [1, 2]
    assert list(rerun["outcome"]) == ["interrupted", "success"]
    assert rerun["outcome_reason"].iloc[0] == "test"
    assert rerun["seed"].iloc[0] != rerun["seed"].iloc[1]


def test_tlx_csv_has_one_row_per_participant_task_and_system_with_the_raw_tlx(made, bundle):
    tlx = read_csv(bundle / "tlx.csv", "tlx.csv")
    assert not tlx.duplicated(["participant", "task", "system"]).any()
    assert {(r.participant, r.system) for r in tlx.itertuples()} == set(made.tlx)
    for row in tlx.itertuples():
        answers = made.tlx[(row.participant, row.system)]
        subscales = ["mental", "physical", "temporal", "performance", "effort", "frustration"]
        assert [getattr(row, key) for key in subscales] == [answers[key] for key in subscales]
        assert row.raw_tlx == pytest.approx(sum(answers.values()) / 6)
        assert row.responses == 1


def test_likert_csv_is_long_one_row_per_item(made, bundle):
    likert = read_csv(bundle / "likert.csv", "likert.csv")
    assert len(likert) == 5 * len(made.likert)
    for row in likert.itertuples():
        assert row.rating == made.likert[(row.participant, row.system)][row.item]


def test_rankings_csv_is_long_with_the_real_system_of_each_label_ranked(session, made, bundle):
    rankings = read_csv(bundle / "rankings.csv", "rankings.csv")
    (first,) = [p for p in made.participants if p.code == "P01"]
    labels = made.rankings["P01"]
    assert list(rankings["rank"]) == [1, 2]
    assert list(rankings["system_label"]) == labels
    label_to_system = {f"System {chr(65 + i)}": system for i, system in enumerate(first.system_order)}
    assert list(rankings["system"]) == [label_to_system[label] for label in labels]
    stored = session.exec(select(Ranking)).one()
    assert list(rankings["system"]) == stored.systems


def test_participants_csv_holds_orders_status_and_demographics(session, made, bundle):
    participants = read_csv(bundle / "participants.csv", "participants.csv")
    assert list(participants["participant"]) == ["P01", "P02", "P03"]
    assert list(participants["status"]) == ["finished", "active", "withdrawn"]
    for row, stored in zip(participants.itertuples(), made.participants, strict=True):
        session.refresh(stored)
        assert row.system_order.split(";") == stored.system_order
        assert row.slot == stored.slot
        assert (row.step, row.dead_zone) == (stored.step + 1, stored.dead_zone)
    assert participants["gender"].iloc[0] == "NA, in my words", (
        "text that looks like a missing value stays text"
    )
    assert pd.isna(participants["age"].iloc[2])
    assert pd.isna(participants["gender"].iloc[2])


def test_times_are_iso_8601_utc_to_the_second_and_match_the_stored_ones(session, made, bundle):
    datetimes = [column for column in CODEBOOK if column.type == "datetime"]
    assert datetimes
    for column in datetimes:
        cells = [row[column.name] for row in rows_of(bundle / column.file)]
        assert all(ISO_UTC.match(cell) for cell in cells if cell), (column.file, column.name)
    trials = {int(row["trial_id"]): row for row in rows_of(bundle / "trials.csv")}
    for trial in session.exec(select(Trial)):
        assert trials[trial.id]["started_at"] == trial.started_at.astimezone(UTC).strftime(
            "%Y-%m-%dT%H:%M:%SZ"
        )
    (finished,) = [row for row in rows_of(bundle / "participants.csv") if row["participant"] == "P01"]
    stored = session.exec(select(Participant).where(col(Participant.code) == "P01")).one()
    assert finished["finished_at"] == stored.finished_at.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def test_booleans_are_written_as_1_and_0_and_missing_values_as_empty_cells(bundle):
    for column in CODEBOOK:
        if column.type == "boolean":
            cells = {row[column.name] for row in rows_of(bundle / column.file)}
            assert cells <= {"0", "1", ""}, (column.file, column.name, cells)
    for file in FILES:
        cells = {cell for row in rows_of(bundle / file) for cell in row.values()}
        assert not cells & {"nan", "NaN", "None", "<NA>", "NaT", "null"}, file


# Reading back


@pytest.mark.parametrize("name", ["participants", "trials", "tlx", "likert", "rankings"])
def test_pandas_reads_each_file_back_with_the_codebooks_types_as_the_frames_hold_it(
    session, made, bundle, name
):
    file = f"{name}.csv"
    expected = frames(session, made.study.id)[name]
    read = read_csv(bundle / file, file)
    for column in [c for c in CODEBOOK if c.file == file]:
        assert str(read[column.name].dtype) == dtype_of(column), column.name
        assert str(expected[column.name].dtype) == dtype_of(column), column.name
        if column.type == "datetime":
            expected[column.name] = expected[column.name].dt.floor("s")
    pd.testing.assert_frame_equal(read, expected)


def test_plain_pandas_reads_the_files_with_one_header_and_no_index_column(bundle):
    for file in FILES:
        plain = pd.read_csv(bundle / file, keep_default_na=False, na_values=[""])
        assert list(plain.columns) == names_of(file)
    trials = pd.read_csv(bundle / "trials.csv")
    assert trials["completion_time_s"].dtype == np.float64
    assert trials["mode_switches"].dtype in (np.float64, np.int64)


# Ticks


def test_ticks_csv_is_the_decoded_log_of_every_trial(session, made, bundle):
    ticks = read_csv(bundle / "ticks.csv", "ticks.csv")
    assert sorted(set(ticks["trial_id"])) == sorted(made.logs)
    for key, rows in ticks.groupby("trial_id"):
        trial_id = int(key)
        batches = session.exec(select(TickBatch).where(col(TickBatch.trial_id) == trial_id)).all()
        log = records_of(batches)
        assert len(rows) == len(log) == len(made.logs[trial_id])
        assert list(rows["tick"]) == [r["tick"] for r in log]
        assert list(rows["t_s"]) == [r["t"] for r in log], "float64: exact"
        axes = rows[["axis_x", "axis_y", "axis_twist"]].to_numpy().tolist()
        assert axes == [r["axes"] for r in log], "the stick is exact (float64)"
        for button in BUTTONS:
            assert list(rows[f"button_{button}"]) == [button in r["buttons"] for r in log]
        assert list(rows["present"]) == [r["present"] for r in log]
        assert list(rows["success"]) == [r["success"] for r in log]
        assert list(rows["mode"]) == [r["mode"] for r in log]
        as_float32 = {
            "q": [f"q{j}" for j in range(1, 8)],
            "qd": [f"qd{j}" for j in range(1, 8)],
            "pinch_pos": ["pinch_x", "pinch_y", "pinch_z"],
            "pinch_quat": ["pinch_qw", "pinch_qx", "pinch_qy", "pinch_qz"],
        }
        for field, names in as_float32.items():
            np.testing.assert_array_equal(
                rows[names].to_numpy(np.float32), np.array([r[field] for r in log], dtype=np.float32)
            )
        for field in ("gripper", "gripper_command"):
            np.testing.assert_array_equal(
                rows[field].to_numpy(np.float32), np.float32([r[field] for r in log])
            )
        for key, *_ in PROGRESS_KEYS:
            written = [None if pd.isna(v) else v for v in rows[f"progress_{key}"]]
            stored = [r["progress"].get(key) for r in log]
            assert [v is None for v in written] == [v is None for v in stored], key
            pairs = [(w, v) for w, v in zip(written, stored, strict=True) if v is not None]
            assert all(np.float32(w) == np.float32(v) for w, v in pairs), key


def test_tick_frames_of_the_study_trials_are_the_rows_of_ticks_csv(session, made, bundle):
    pages = list(tick_frames(session, study_trials(session, made.study.id), page_batches=3))
    assert len(pages) > len(made.logs), "several pages per trial"
    streamed = pd.concat(pages, ignore_index=True)
    pd.testing.assert_frame_equal(streamed, read_csv(bundle / "ticks.csv", "ticks.csv"))


def test_progress_keys_no_task_reports_are_kept_as_json(made, bundle):
    ticks = read_csv(bundle / "ticks.csv", "ticks.csv")
    other = ticks["progress_other"].dropna()
    assert len(other) == 20, "the 20 records with an unknown key"
    assert {json.loads(cell)["mystery"] for cell in other} == {"x"}
    varying = ticks[ticks["progress_dot_on_board"].notna()]
    assert set(varying["progress_dot_on_board"]) == {True, False}
    assert varying[~varying["progress_dot_on_board"].astype(bool)]["progress_dot_to_target_m"].isna().all()


# The zip, errors


def test_the_zip_holds_the_same_files_as_the_folder(session, made, bundle):
    out = io.BytesIO()
    before = datetime.now(UTC).replace(microsecond=0, tzinfo=None) - timedelta(seconds=2)
    write_zip(session, made.study.id, out)
    with zipfile.ZipFile(io.BytesIO(out.getvalue())) as archive:
        folder = f"study-{made.study.id}"
        assert sorted(archive.namelist()) == sorted(f"{folder}/{name}" for name in BUNDLE_FILES)
        for entry in archive.infolist():  # dated when exported (UTC), not zipfile's 1980-01-01
            assert datetime(*entry.date_time) >= before, entry.filename
            assert entry.compress_type == zipfile.ZIP_DEFLATED, entry.filename
        for file in FILES:
            assert archive.read(f"{folder}/{file}") == (bundle / file).read_bytes(), file
        described = json.loads(archive.read(f"{folder}/study.json"))
    assert described["preset_version"] == "export-1"
    assert described["protocol"] == made.study.protocol
    assert ISO_UTC.match(described["exported_at"])
    assert described["files"]["ticks.csv"]["rows"] == sum(len(log) for log in made.logs.values())


def test_an_unknown_study_is_a_clear_error_and_writes_nothing(session, made, exports):
    with pytest.raises(ExportError, match=rf"no study has id 999; the studies: {made.study.id}"):
        frames(session, 999)
    with pytest.raises(ExportError, match="no study has id 999"):
        write_bundle(session, 999, exports / "out")
    assert list(exports.iterdir()) == []


def test_a_folder_that_is_not_empty_is_refused_and_left_as_it_was(session, made, exports):
    (exports / "notes.txt").write_text("mine")
    with pytest.raises(ExportError, match="not an empty folder"):
        write_bundle(session, made.study.id, exports)
    assert [p.name for p in exports.iterdir()] == ["notes.txt"]


def test_a_corrupt_batch_names_its_trial_and_leaves_no_folder(own_session, own_made, exports):
    session, made = own_session, own_made
    batch = session.exec(select(TickBatch).order_by(col(TickBatch.id))).first()
    batch.data = b"PGTL\x01garbage"
    session.add(batch)
    session.commit()
    with pytest.raises(ExportError, match=rf"trial {batch.trial_id}: stored tick batch {batch.seq}"):
        write_bundle(session, made.study.id, exports / "out")
    assert list(exports.iterdir()) == []


def test_a_repeated_questionnaire_keeps_the_latest_and_counts_them(own_session, own_made):
    session, made = own_session, own_made
    first = session.exec(
        select(Response).where(col(Response.instrument) == "tlx").order_by(col(Response.id))
    ).first()
    again = Response(
        participant_id=first.participant_id,
        preset_version=first.preset_version,
        step_key=f"{first.step_key}-again",
        instrument="tlx",
        block=first.block,
        system=first.system,
        task=first.task,
        answers={key: 100 for key in first.answers},
    )
    session.add(again)
    session.commit()
    tlx = frames(session, made.study.id)["tlx"]
    (code,) = [p.code for p in made.participants if p.id == first.participant_id]
    cell = tlx[(tlx["participant"] == code) & (tlx["system"] == first.system)]
    assert len(cell) == 1
    assert (cell["step_key"].iloc[0], cell["raw_tlx"].iloc[0], cell["responses"].iloc[0]) == (
        again.step_key,
        100.0,
        2,
    )


# The experimenter's actions, as the export shows them


def test_an_invalidated_trial_stays_with_its_reason_and_its_step_is_queued(own_session, own_made):
    session, made = own_session, own_made
    (recorded,) = session.exec(
        select(Trial).where(
            col(Trial.kind) == "recorded", col(Trial.participant_id) == made.participants[0].id
        )
    ).all()[:1]
    invalidate_trial(session, recorded.id, "the participant was interrupted", actor="cli:test")
    exported = frames(session, made.study.id)
    row = exported["trials"].set_index("trial_id").loc[recorded.id]
    assert (row["outcome"], row["outcome_reason"]) == ("invalidated", "the participant was interrupted")
    assert row["completion_time_s"] == recorded.completion_time_s, "its metrics stay"
    (first,) = exported["participants"][exported["participants"]["participant"] == "P01"].itertuples()
    assert (first.redo_steps, first.step_key, first.status) == (
        recorded.step_key,
        recorded.step_key,
        "active",
    )


def test_a_participants_deleted_data_are_in_no_file(own_session, own_made, exports):
    session, made = own_session, own_made
    second = made.participants[1]
    delete_data(session, second, actor="cli:test", reason="asked to")
    write_bundle(session, made.study.id, exports / "out")
    participants = read_csv(exports / "out" / "participants.csv", "participants.csv")
    (row,) = participants[participants["participant"] == second.code].itertuples()
    assert row.status == "withdrawn"
    assert not pd.isna(row.data_deleted_at)
    assert pd.isna(row.age)
    for file in ("trials.csv", "tlx.csv", "likert.csv", "rankings.csv", "ticks.csv"):
        assert second.code not in set(read_csv(exports / "out" / file, file)["participant"]), file


def test_docs_export_md_lists_every_column_of_the_codebook():
    text = (Path(__file__).parents[2] / "docs" / "export.md").read_text(encoding="utf-8")
    listed = text[text.index("## Every column") :]
    for file in FILES:
        section = listed[listed.index(f"### {file}") :]
        following = section.find("\n### ", 1)
        section = section if following < 0 else section[:following]
        assert re.findall(r"^\| `([^`]+)` \|", section, flags=re.MULTILINE) == names_of(file), file


# Which SCL weights a trial ran with

SCL_AND_PNG = Preset.from_protocol(
    {
        **load_preset("paper-user-study").protocol(),
        "name": "scl-export",
        "version": "scl-export-1",
        "systems": [{"name": "scl"}, {"name": "png"}],
        "tasks": [{"scene": "cereal"}],
        "practice_trials": 0,
        "recorded_trials": 1,
        "questionnaires_per_block": [],
        "final": None,
    }
)
"""Both systems' tutorials (in the practice scene) and a recorded cereal trial each."""


SCL_IDENTITY_KEYS = ("scl_weights", "scl_weights_sha256", "scl_digest_method")


def test_every_system_identity_is_the_codebooks_columns():
    assert SCL_WEIGHT_TASKS == TRAINED_TASKS
    for name in controllers.SYSTEM_NAMES:
        scenes_run = SCENE_WEIGHTS if name == "scl" else scenes.SCENE_NAMES
        for scene in scenes_run:
            keys = tuple(controllers.system_identity(name, scene))
            expected = SCL_IDENTITY_KEYS if name == "scl" else (STICK_AFTER_SWITCH,)
            assert keys == expected, (name, scene)
    assert set(IDENTITY_KEYS) == {*SCL_IDENTITY_KEYS, STICK_AFTER_SWITCH}
    assert STICK_BEHAVIOURS == BEHAVIOURS


def test_trials_csv_says_which_weights_each_scl_trial_ran_with(own_session, exports):
    study, (participant,) = create_study(
        own_session, SCL_AND_PNG, 1, contact=LAB_CONTACT, known_systems=controllers.SYSTEM_NAMES
    )
    while (step := current_step(own_session, participant)).kind != "finish":
        if step.kind not in ("trial", "tutorial"):
            body = {"consent": True} if step.kind == "consent" else {}
            complete_step(own_session, participant, step.key, body)
            continue
        trial = start_trial(own_session, participant, step.key, identify=controllers.system_identity)
        records = moving_records(30)
        store_log(own_session, trial, records)
        if step.kind == "tutorial":
            complete_step(own_session, participant, step.key, {})
        else:
            metrics = trial_metrics(records, trial.settings["pause_threshold_s"])
            finish_trial(own_session, trial.id, "success", metrics, ticks=len(records))
    write_bundle(own_session, study.id, exports / "out")
    rows = rows_of(exports / "out" / "trials.csv")
    ran = {(row["system"], row["task"]) for row in rows}
    assert ran == {(system, task) for system in ("scl", "png") for task in ("practice", "cereal")}
    for row in rows:
        if row["system"] != "scl":
            assert (row["scl_weights"], row["scl_weights_sha256"]) == ("", "")
            assert row["stick_after_switch"] == "waits-for-neutral"
            continue
        assert row["stick_after_switch"] == ""
        # the practice scene runs the banana's map, each task its own
        task = "banana" if row["task"] == "practice" else row["task"]
        assert row["scl_weights"] == task
        assert row["scl_weights_sha256"] == load_task_model(task).digest
        assert re.fullmatch(r"[0-9a-f]{64}", row["scl_weights_sha256"])
        assert row["scl_digest_method"] == "weights-sha256-v1"
    read = read_csv(exports / "out" / "trials.csv", "trials.csv")
    assert read["scl_weights"].isna().sum() == 2


# Text a spreadsheet would run as a formula (OWASP's CSV injection)

FORMULA_GENDERS = ('=HYPERLINK("http://x","y")', "+1", "@SUM(A1)", "-1", "'=quoted already")
"""Answers of the about-you form that Excel or LibreOffice would run (or, "-1", turn
into a number; the last tests that a quote already there reads back exactly)."""
STORED_ONLY_GENDERS = ("\t=1+1",)
"""Refused by the form (control characters), stored by another way: the export must
not rely on the form. (A carriage return is neutralised too, tests/study/
test_export_formulas.py; pandas' writer leaves a cell holding one unquoted, which a
CSV reader takes as a line end, so it is not read back here.)"""
FORMULA_REASON = '=cmd|" /C calc"!A0 (the stick stuck)'
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
"""OWASP's list of the characters a formula may begin with."""


def test_text_a_spreadsheet_would_run_is_written_with_a_leading_quote_and_numbers_stay_numbers(
    own_session, own_made, exports
):
    session, made = own_session, own_made
    added = enrol_many(session, made.study, len(FORMULA_GENDERS) + len(STORED_ONLY_GENDERS))
    for participant, gender in zip(added, FORMULA_GENDERS, strict=False):
        while current_step(session, participant).kind != "about_you":
            do_step(session, made, participant, 90)
        complete_step(session, participant, "about-you", {"gender": gender})
    for participant, gender in zip(added[len(FORMULA_GENDERS) :], STORED_ONLY_GENDERS, strict=True):
        participant.gender = gender
        session.add(participant)
    session.commit()
    recorded = session.exec(
        select(Trial).where(
            col(Trial.kind) == "recorded", col(Trial.participant_id) == made.participants[0].id
        )
    ).first()
    invalidate_trial(session, recorded.id, FORMULA_REASON, actor="cli:test")
    write_bundle(session, made.study.id, exports / "out")
    out = exports / "out"

    genders = {row["participant"]: row["gender"] for row in rows_of(out / "participants.csv")}
    for participant, gender in zip(added, FORMULA_GENDERS + STORED_ONLY_GENDERS, strict=True):
        assert genders[participant.code] == "'" + gender, "one quote before it, the rest as given"
    reasons = {int(row["trial_id"]): row["outcome_reason"] for row in rows_of(out / "trials.csv")}
    assert reasons[recorded.id] == "'" + FORMULA_REASON

    for file in FILES:
        types = {column.name: column.type for column in CODEBOOK if column.file == file}
        for row in rows_of(out / file):
            for name, cell in row.items():
                if types[name] == "text":
                    assert not cell.startswith(FORMULA_STARTS), (file, name, cell)
                elif cell.startswith("-"):
                    float(cell)  # a negative number, written as one
    axes = pd.read_csv(out / "ticks.csv", usecols=["axis_y"])["axis_y"]
    assert axes.dtype == np.float64
    assert (axes < 0).any(), "negative numbers stay numbers"

    read_back = read_csv(out / "participants.csv", "participants.csv").set_index("participant")["gender"]
    for participant, gender in zip(added, FORMULA_GENDERS + STORED_ONLY_GENDERS, strict=True):
        assert read_back[participant.code] == gender, "read_csv drops the quote again"
    assert (
        read_csv(out / "trials.csv", "trials.csv").set_index("trial_id")["outcome_reason"][recorded.id]
        == FORMULA_REASON
    )


def rotation_progress(n: int, inside_from: int) -> list[dict]:
    """The rotation task's progress for ``n`` ticks: the dot 60 mm from the target's
    centre, then 10 mm from tick ``inside_from`` on (inside: the circle is 30 mm)."""
    return [
        {"dot_on_board": True, "dot_to_target_m": 0.06 if i < inside_from else 0.01, "dwell_s": 0.0}
        for i in range(n)
    ]


def test_trials_csv_has_the_rotation_tasks_first_entry_from_the_stored_log(own_session, exports):
    study, (participant,) = create_study(
        own_session, "paper-rotation-study", 1, contact=LAB_CONTACT, known_systems=controllers.SYSTEM_NAMES
    )
    entered = {"b1-practice-1": None, "b1-trial-1": 90}
    while (step := current_step(own_session, participant)).key in ("welcome", "consent", "about-you"):
        complete_step(own_session, participant, step.key, {"consent": True} if step.kind == "consent" else {})
    for key in ("joystick", "b1-tutorial"):
        complete_step(own_session, participant, key, {})
    for key, inside_from in entered.items():
        trial = start_trial(own_session, participant, key)
        progress = rotation_progress(150, 150 if inside_from is None else inside_from)
        store_log(own_session, trial, moving_records(150, progress=progress, success=False))
        stored = records_of(own_session.exec(select(TickBatch).where(col(TickBatch.trial_id) == trial.id)))
        metrics = trial_metrics(stored, trial.settings["pause_threshold_s"])
        finish_trial(own_session, trial.id, "timeout", metrics, ticks=len(stored))
    write_bundle(own_session, study.id, exports / "out")
    rows = {row["step_key"]: row for row in rows_of(exports / "out" / "trials.csv")}
    assert rows["b1-trial-1"]["first_target_entry_s"] == "0.9", "tick 90 at 100 Hz"
    assert rows["b1-practice-1"]["first_target_entry_s"] == "", "the dot never came inside"


def test_trials_csv_says_what_started_each_clock_and_which_metrics_counted_it(own_session, exports):
    """The view_shown event's wait and ``by`` (the page's view, or a client's first input);
    none for a trial that logged none. A trial with metrics says the version of the
    definitions they were counted with (stalls left out of the pauses); one without, none."""
    study, (participant,) = create_study(
        own_session, "paper-rotation-study", 1, contact=LAB_CONTACT, known_systems=controllers.SYSTEM_NAMES
    )
    while (step := current_step(own_session, participant)).key in ("welcome", "consent", "about-you"):
        complete_step(own_session, participant, step.key, {"consent": True} if step.kind == "consent" else {})
    for key in ("joystick", "b1-tutorial"):
        complete_step(own_session, participant, key, {})
    ended = {}
    for key, by, outcome in (
        ("b1-practice-1", "view", "interrupted"),
        ("b1-practice-1", "input", "timeout"),
        ("b1-trial-1", None, "timeout"),
    ):
        trial = start_trial(own_session, participant, key)
        store_log(own_session, trial, moving_records(40, success=False))
        if by is not None:
            detail = {"wait_s": 2.5 if by == "view" else 0.25, "by": by}
            own_session.add(
                TrialEvent(
                    trial_id=trial.id,
                    preset_version=trial.preset_version,
                    tick=0,
                    t=0.0,
                    kind="view_shown",
                    detail=detail,
                )
            )
            own_session.commit()
        stored = records_of(own_session.exec(select(TickBatch).where(col(TickBatch.trial_id) == trial.id)))
        metrics = trial_metrics(stored, trial.settings["pause_threshold_s"]) if outcome == "timeout" else None
        finish_trial(own_session, trial.id, outcome, metrics, ticks=len(stored), reason="test")
        ended[(key, outcome)] = trial.id
    write_bundle(own_session, study.id, exports / "out")
    rows = {int(row["trial_id"]): row for row in rows_of(exports / "out" / "trials.csv")}
    shown = [
        (rows[i]["view_wait_s"], rows[i]["clock_started_by"], rows[i]["metrics_version"])
        for i in ended.values()
    ]
    assert METRICS_VERSION >= 2, "the version that leaves stalls out of the pauses"
    assert shown == [
        ("2.5", "view", ""),
        ("0.25", "input", str(METRICS_VERSION)),
        ("", "", str(METRICS_VERSION)),
    ]
