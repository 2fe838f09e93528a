"""The codebook: every column of every file of an export bundle, with its meaning,
unit, type and allowed values. It is the one source of truth: the frames and the
CSV writers take their columns (names, order, types) from here, and
``codebook.csv`` is this table written out.

Types, as written in the CSV files:

- ``integer``: digits; ``number``: a decimal number (``.`` as the decimal mark);
- ``text``: UTF-8, quoted when it holds a comma, a quote or a line break; a cell that
  begins with ``=``, ``+``, ``-``, ``@``, a tab, a carriage return or ``'`` is written
  with a ``'`` before it (:data:`TEXT_NEUTRALISED`);
- ``boolean``: ``1`` (true) or ``0`` (false), which pandas, R and SPSS all read as numbers;
- ``datetime``: ISO 8601 in UTC to the second, ``2026-12-16T10:30:00Z``.

An empty cell is a missing value in every file.
"""

from __future__ import annotations

from dataclasses import dataclass

from study.metrics import METRICS_VERSION
from study.protocol.presets import MODE_NAMES
from study.protocol.questionnaires import (
    AGES,
    EXPERIENCE,
    GENDER_MAX_CHARS,
    HANDEDNESS,
    LIKERT_ITEMS,
    TLX_SUBSCALES,
)
from study.storage.tables import PARTICIPANT_STATUSES, RANKING_KINDS, TRIAL_KINDS, TRIAL_OUTCOMES

TYPES = ("integer", "number", "text", "boolean", "datetime")
TIME_FORMAT = "%Y-%m-%dT%H:%M:%SZ"
"""ISO 8601, UTC, whole seconds (the stored microseconds are cut, not rounded)."""
TEXT_NEUTRALISED = (
    "Text: a cell that begins with =, +, -, @, a tab, a carriage return or ' is written with one ' "
    "before it, so that no spreadsheet runs it as a formula (OWASP's CSV injection advice); drop that "
    "one leading ' to read the text back. A number typed as text (a gender of -1) is text, written '-1. "
    "Integer, number, boolean and datetime cells are never changed (-0.5 stays a number)."
)
"""How text cells are kept from running as formulas (:mod:`study.export.formulas`)."""
BOOLEAN_VALUES = "1 (true), 0 (false)"
DATETIME_VALUES = "ISO 8601 UTC, YYYY-MM-DDTHH:MM:SSZ"
JOINED = ";"
"""Lists (a participant's system order) are written as one text cell, joined by this."""
BUTTONS = ("mode", "open", "close")
"""The joystick's buttons (controllers.BUTTONS; a test checks they agree)."""
IDENTITY_KEYS = ("scl_weights", "scl_weights_sha256", "scl_digest_method", "stick_after_switch")
"""The keys of what a trial's system depended on besides its settings
(``Trial.settings["system_identity"]``, from ``controllers.system_identity``: SCL's
weights; the other systems, how a mode takes a stick held through a switch). Each is
a column of trials.csv; a test checks that every system gives only these."""
CLOCK_STARTERS = ("view", "input")
"""What can start a study trial's clock: the view_shown event's ``by`` (server/live/loop.py)."""
STICK_BEHAVIOURS = ("waits-for-neutral", "taken-at-once")
"""controllers.stick_after_switch.BEHAVIOURS (a test checks they agree)."""
SCL_WEIGHT_TASKS = ("banana", "cereal", "cabinet")
"""The tasks SCL has trained weights for (controllers.scl.model.TRAINED_TASKS; a test
checks they agree)."""


@dataclass(frozen=True)
class Column:
    """A column of an export file. ``float32``: written with float32's 7 significant
    digits, the precision it is stored with (docs/trial-log.md)."""

    file: str
    name: str
    meaning: str
    unit: str = ""
    type: str = "text"
    allowed: str = ""
    float32: bool = False

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"column {self.file}:{self.name}: type {self.type!r} is not one of {TYPES}")


def _one_of(values: tuple[str, ...] | range) -> str:
    return " | ".join(str(value) for value in values)


_DEFAULTS = ("", "text", "")
"""unit, type and allowed values of a column that does not give them."""


def _codebook(file: str, *columns: tuple[str, ...] | Column) -> tuple[Column, ...]:
    """Columns of ``file`` from (name, meaning, unit, type, allowed) tuples or Columns."""
    made = []
    for column in columns:
        if isinstance(column, Column):
            made.append(column)
            continue
        name, meaning, unit, kind, allowed = (*column, *_DEFAULTS[len(column) - 2 :])
        if kind == "boolean" and not allowed:
            allowed = BOOLEAN_VALUES
        if kind == "datetime" and not allowed:
            allowed = DATETIME_VALUES
        made.append(Column(file, name, meaning, unit, kind, allowed))
    return tuple(made)


_PARTICIPANT_KEY = ("participant", "The participant's code within the study, e.g. P01.")
_SYSTEM_REAL = ("system", "The control system, by its real name (participants saw only its label).")
_SYSTEM_LABEL = (
    "system_label",
    'The neutral label the participant saw for the system ("System A" is the first met).',
)
_PRESET_VERSION = ("preset_version", "The version of the protocol preset the row was made under.")
_STEP_KEY = ("step_key", 'The key of the plan step, e.g. "b1-trial-2" (block 1, recorded trial 2).')
_BLOCK = (
    "block",
    "The block: one task with one system, numbered from 1 in the participant's order.",
    "",
    "integer",
)
_TASK = (
    "task",
    "The task scene.",
    "",
    "text",
    "banana | cereal | cabinet | rotation | translation | practice",
)
_SUBMITTED = ("submitted_at", "When the answers were submitted.", "", "datetime")
_RESPONSES = (
    "responses",
    "How many answers of this questionnaire the participant gave for this task and system (more than 1 "
    "after a block was run again): the row holds the latest.",
    "",
    "integer",
    "1 or more",
)

PARTICIPANTS = _codebook(
    "participants.csv",
    _PARTICIPANT_KEY,
    ("status", "Where the participant stands in the study.", "", "text", _one_of(PARTICIPANT_STATUSES)),
    ("slot", "The Latin-square row of the participant's system order (0-based).", "", "integer", "0 or more"),
    ("system_order", f"Real system names in the order the participant met them, joined by {JOINED!r}."),
    ("task_order", f"Task scenes in the order the participant did them, joined by {JOINED!r}."),
    (
        "age",
        "Age, as the participant gave it (optional).",
        "years",
        "integer",
        f"{AGES.start} to {AGES.stop - 1}",
    ),
    (
        "gender",
        "Gender in the participant's own words (optional).",
        "",
        "text",
        f"up to {GENDER_MAX_CHARS} characters",
    ),
    ("handedness", "The hand the participant uses most (optional).", "", "text", _one_of(HANDEDNESS)),
    (
        "robot_experience",
        "How much the participant had used robot arms (optional).",
        "",
        "text",
        _one_of(EXPERIENCE),
    ),
    (
        "joystick_experience",
        "How much the participant had used joysticks or gamepads (optional).",
        "",
        "text",
        _one_of(EXPERIENCE),
    ),
    (
        "dead_zone",
        "The stick's dead zone for this participant.",
        "fraction of full deflection",
        "number",
        "0 to 0.9",
    ),
    ("speed_scale", "Factor on the study's speed caps for this participant.", "", "number", "above 0"),
    ("mapping", "The joystick page's mapping of gamepad axes and buttons, as JSON (empty: the default)."),
    ("created_at", "When the participant was enrolled.", "", "datetime"),
    ("consented_at", "When the participant consented.", "", "datetime"),
    ("last_seen_at", "When the participant's link last changed or read their state.", "", "datetime"),
    ("finished_at", "When the participant reached the end of the study.", "", "datetime"),
    (
        "data_deleted_at",
        "When the participant's data were deleted at their request (their trials, answers and "
        "demographics are then gone from every file).",
        "",
        "datetime",
    ),
    (
        "step",
        "The number of the participant's current step in their plan (1 is the first step): the "
        '"Step 7 of 53" their page shows. A step queued again after an invalid trial shows its own '
        "number (step_key is that step).",
        "",
        "integer",
    ),
    ("steps", "The number of steps in the participant's plan.", "", "integer"),
    ("step_key", "The key of the participant's current step (a step queued again comes first)."),
    (
        "redo_steps",
        f"Trial steps queued to run again after a trial was marked invalid, in order, joined by {JOINED!r}.",
    ),
    _PRESET_VERSION,
)

TRIALS = _codebook(
    "trials.csv",
    ("trial_id", "The trial's id in the study database (ticks.csv refers to it).", "", "integer"),
    _PARTICIPANT_KEY,
    _BLOCK,
    _SYSTEM_REAL,
    _SYSTEM_LABEL,
    _TASK,
    (
        "kind",
        "practice and recorded trials run in a block; free trials are a tutorial's practice.",
        "",
        "text",
        _one_of(TRIAL_KINDS),
    ),
    ("index", "The trial's number within its block and kind, from 1.", "", "integer", "1 or more"),
    (
        "attempt",
        "1, plus the earlier interrupted or invalidated runs of the same step.",
        "",
        "integer",
        "1 or more",
    ),
    _STEP_KEY,
    (
        "seed",
        "The scene's seed (start noise and the task's randomness). Up to 2^63 - 1: read it as text in R "
        "and SPSS, whose numbers keep only 15-16 digits.",
        "",
        "integer",
        "0 to 9223372036854775807",
    ),
    ("scene_options", "The task's options for this trial, as JSON (e.g. the rotation task's target)."),
    (
        "modes",
        f"The modes the system allowed in this trial, joined by {JOINED!r} (the first is the starting mode).",
    ),
    (
        "outcome",
        "How the trial ended (running: not yet). success and timeout complete the step; interrupted, "
        "abandoned and invalidated trials run again as the next attempt.",
        "",
        "text",
        _one_of(TRIAL_OUTCOMES),
    ),
    ("outcome_reason", "Why the trial was interrupted, abandoned or invalidated, in words."),
    (
        "counts",
        "Whether the analysis's Table II counts the trial: a recorded trial (never practice or free) "
        "that ended in success or timeout (a timeout at the time limit, with its logged values), the "
        "latest such attempt of its step, of a participant who is not excluded. Interrupted, abandoned, "
        "invalidated and running trials do not count. A participant who lacks a task x system of a "
        "metric is then left out of that metric (left_out.csv of the analysis says who).",
        "",
        "boolean",
    ),
    ("started_at", "When the trial started (wall clock).", "", "datetime"),
    ("ended_at", "When the trial ended (wall clock; empty while running).", "", "datetime"),
    (
        "view_wait_s",
        "Wall-clock time from the trial's live session starting its control loop (once its process, scene, "
        "control system and 3D view server are built, after Start was pressed: started_at is the press) "
        "until the page reported its 3D view drawn, or the first input came (a client without a view): "
        "the participant's own wait for the view, not the server's start-up. The trial's clock, and "
        "completion_time_s, start then. Empty if the view was never shown (the trial was interrupted first) "
        "and for trials recorded before this was logged.",
        "s",
        "number",
    ),
    (
        "clock_started_by",
        "What started the trial's clock: view, the page's report that its 3D view had drawn (every "
        "participant's page), or input, the first input of a client without a view (an API client, a bot). "
        "Empty when view_wait_s is.",
        "",
        "text",
        _one_of(CLOCK_STARTERS),
    ),
    (
        "slowed_s",
        "Wall-clock time the trial's session gave up, fallen more than 0.25 s behind real time (an "
        "overloaded machine; docs/trial-log.md, slowed events): its simulated time, and so "
        "completion_time_s, ran that much slower than real time. 0: it kept to real time (and for trials "
        "recorded before this was logged). A trial above a few tenths of a second ran in slow motion: "
        "flag it.",
        "s",
        "number",
    ),
    (
        "completion_time_s",
        "Simulated time from the first tick to the first tick of success, else to the last tick.",
        "s",
        "number",
    ),
    ("mode_switches", "Changes of mode up to the end of the trial.", "", "integer", "0 or more"),
    (
        "pauses",
        "Times the stick was back at neutral for at least pause_threshold_s between two inputs. Ticks with "
        "no input present (a stall of the page or its connection) are neither input nor neutral: a stall "
        "neither ends a pause nor makes one, and its time does not count toward one (from metrics_version "
        "2; version 1 counted a stall as neutral).",
        "",
        "integer",
        "0 or more",
    ),
    ("pause_threshold_s", "The shortest neutral stick counted as a pause.", "s", "number"),
    (
        "metrics_version",
        "The version of the metrics' definitions the trial's metrics were counted with (study.metrics): 2 "
        "leaves stalls out of pauses, 1 (trials stored before it) counted them as neutral; the other metrics "
        "are the same in both. Do not pool pauses of two versions: count a version 1 trial's again from its "
        "log in ticks.csv (pointandgo metrics). Empty for a trial without metrics.",
        "",
        "integer",
        f"1 to {METRICS_VERSION}",
    ),
    ("path_length_m", "The length of the pinch point's path up to the end of the trial.", "m", "number"),
    (
        "first_target_entry_s",
        "Rotation task only: simulated time from the first tick to the first tick with the laser dot inside "
        "the target circle (empty for the other tasks, and if it never got there). completion_time_s also "
        "counts the 1 s the dot must then stay inside.",
        "s",
        "number",
    ),
    *(
        (
            f"time_in_{mode}_s",
            f"Simulated time spent in {mode} mode up to the end of the trial.",
            "s",
            "number",
        )
        for mode in MODE_NAMES
    ),
    ("ticks", "Control ticks recorded, as the trial's end counted them (100 per second).", "", "integer"),
    (
        "ticks_logged",
        "Control ticks in the stored log (ticks.csv has these rows); below ticks if a batch was lost.",
        "",
        "integer",
    ),
    (
        "views",
        "How the page laid out its two 3D views (from the seat, from above: docs/architecture.md), each "
        f"layout with the simulated time [s] it began, joined by {JOINED!r}: inset (the seat's view large, "
        "the view from above small in its corner), enlarged (the view from above over half of it), "
        "swapped (the view from above large). Empty: the page reported none.",
    ),
    ("alpha_rad", "Point and Go's rotation reach alpha.", "rad", "number"),
    (
        "linear_speed_m_s",
        "The pinch speed cap (the study's, times the participant's speed scale).",
        "m/s",
        "number",
    ),
    (
        "angular_speed_rad_s",
        "The tool's turn speed cap (the study's, times the speed scale).",
        "rad/s",
        "number",
    ),
    ("dead_zone", "The stick's dead zone in this trial.", "fraction of full deflection", "number"),
    ("speed_scale", "The participant's factor on the speed caps in this trial.", "", "number"),
    ("start_noise", "Whether the trial started from the scene's noisy start pose.", "", "boolean"),
    ("time_limit_s", "The trial's time limit (empty: none, for free practice).", "s", "number"),
    (
        "guide_arrows",
        "Whether the participant's 3D view drew the control system's guide arrows (Point and Go's: the "
        "way it points, its rotation goal; the other systems have none). 0 since they were taken out of "
        "study trials, so that every system's view shows only the arm, as in the paper; 1 for a trial "
        "recorded before, whose Point and Go participants saw them.",
        "",
        "boolean",
    ),
    (
        "scl_weights",
        "SCL only: the task whose trained weights the trial ran with (the tutorial's practice scene runs "
        "the banana's); empty for the other systems, which have no weights.",
        "",
        "text",
        _one_of(SCL_WEIGHT_TASKS),
    ),
    (
        "scl_weights_sha256",
        "SCL only: the SHA-256 of those weights (each layer's shape and float32 values, not the file's "
        "bytes): the same digest is the same map, a different one a retrained map. Empty for the other "
        "systems.",
        "",
        "text",
        "64 lowercase hexadecimal digits",
    ),
    (
        "scl_digest_method",
        "SCL only: how that digest was computed (weights-sha256-v1: each layer's weight then bias, the "
        "shape then the little-endian float32 bytes). Empty for an SCL trial recorded before the method "
        "was stated, whose digest is weights-sha256-v1 too, and for the other systems.",
        "",
        "text",
        "weights-sha256-v1",
    ),
    (
        "stick_after_switch",
        "Cartesian, png and png-vel: what a mode did with a tilt held through the switch into it. "
        "waits-for-neutral (since issue 18): ignored until the stick had been back at neutral once. "
        "Empty for a trial recorded before, which ran taken-at-once (the new mode took the held tilt at "
        "once: a tip held out of rotation mode drove translation), and for SCL, which has one mode.",
        "",
        "text",
        _one_of(STICK_BEHAVIOURS),
    ),
    _PRESET_VERSION,
)

_QUESTIONNAIRE_KEYS = (_PARTICIPANT_KEY, _BLOCK, _TASK, _SYSTEM_REAL, _SYSTEM_LABEL)
_TLX_MARKS = "0 to 100 in steps of 5"

TLX = _codebook(
    "tlx.csv",
    *_QUESTIONNAIRE_KEYS,
    *(
        (
            subscale.key,
            f"NASA-TLX {subscale.title}: {subscale.question} (0 {subscale.low}, 100 {subscale.high}).",
            "",
            "integer",
            _TLX_MARKS,
        )
        for subscale in TLX_SUBSCALES
    ),
    ("raw_tlx", "Raw TLX: the mean of the six subscales (higher: more workload).", "", "number", "0 to 100"),
    _RESPONSES,
    _STEP_KEY,
    _SUBMITTED,
    _PRESET_VERSION,
)

LIKERT = _codebook(
    "likert.csv",
    *_QUESTIONNAIRE_KEYS,
    (
        "item",
        "The Likert item: "
        + "; ".join(f"{item.key}: {item.question} (1 {item.low}, 7 {item.high})" for item in LIKERT_ITEMS),
        "",
        "text",
        _one_of(tuple(item.key for item in LIKERT_ITEMS)),
    ),
    ("rating", "The participant's rating of the item (7 the most favourable).", "", "integer", "1 to 7"),
    _RESPONSES,
    _STEP_KEY,
    _SUBMITTED,
    _PRESET_VERSION,
)

RANKINGS = _codebook(
    "rankings.csv",
    _PARTICIPANT_KEY,
    (
        "kind",
        "ranking: every system ranked, best first; preference: the one preferred (rank 1 only).",
        "",
        "text",
        _one_of(RANKING_KINDS),
    ),
    ("rank", "The system's place in the participant's ranking (1 is the best).", "", "integer", "1 or more"),
    _SYSTEM_REAL,
    _SYSTEM_LABEL,
    _STEP_KEY,
    _SUBMITTED,
    _PRESET_VERSION,
)


def _f32(name: str, meaning: str, unit: str = "", kind: str = "number", allowed: str = "") -> Column:
    return Column("ticks.csv", name, meaning, unit, kind, allowed, float32=kind == "number")


PROGRESS_KEYS: tuple[tuple[str, str, str, str], ...] = (
    ("banana_to_bowl_m", "banana: horizontal distance from the banana to the bowl's centre", "m", "number"),
    ("banana_height_m", "banana: the banana's height above the table top", "m", "number"),
    ("banana_in_bowl", "banana: whether the banana is inside the bowl", "", "boolean"),
    ("banana_touched_by_gripper", "banana: whether the gripper touches the banana", "", "boolean"),
    ("particles_in_bowl", "cereal: cereal particles inside the bowl", "", "integer"),
    ("particles_in_box", "cereal: cereal particles still in the box", "", "integer"),
    ("particles_spilled", "cereal: cereal particles neither in the bowl nor in the box", "", "integer"),
    ("fraction_in_bowl", "cereal: the fraction of the particles inside the bowl", "", "number"),
    ("box_height_m", "cereal: the box's height above the table top", "m", "number"),
    ("door_angle_deg", "cabinet: the door's angle from closed (positive: open)", "deg", "number"),
    ("pinch_height_m", "practice: the pinch point's height above the table top", "m", "number"),
    ("props_lifted", "practice: props lifted off where they stood", "", "integer"),
    ("dot_on_board", "rotation: whether the laser dot is on the board", "", "boolean"),
    ("dot_to_target_m", "rotation: distance from the laser dot to the target circle's centre", "m", "number"),
    ("dwell_s", "rotation: how long the dot has stayed in the target", "s", "number"),
    (
        "pinch_to_opening_m",
        "translation: distance from the pinch point to the goalpost opening's centre",
        "m",
        "number",
    ),
    ("pinch_depth_m", "translation: the pinch point's depth along the goalpost channel", "m", "number"),
    ("touching_goalpost", "translation: whether the robot touches the goalpost", "", "boolean"),
    ("goalpost_touches", "translation: new contacts of the robot with the goalpost so far", "", "integer"),
)
"""Every key a task reports in its progress (scenes/tasks/*.py; a test reads them all
from the tasks' code). A key no task here reports goes to ``progress_other``."""

_JOINTS = range(1, 8)
_AXES = (
    ("x", "tilt right +"),
    ("y", "tilt forward (away from the participant) +"),
    ("twist", "twist counter-clockwise seen from above +"),
)

TICKS = (
    *_codebook(
        "ticks.csv",
        ("trial_id", "The trial (trials.csv's trial_id).", "", "integer"),
        _PARTICIPANT_KEY,
        (
            "tick",
            "The control tick's index in the trial, from 0 (the start, before any input; 100 per second).",
            "",
            "integer",
        ),
        ("t_s", "Simulated time since the trial's start (tick x 0.01 s).", "s", "number"),
        *(
            (
                f"axis_{axis}",
                f"Stick axis {axis} of the sample the tick handed the control system, after the dead zone: "
                f"{sense}. The raw input: a mode that waits for a neutral stick after a switch "
                "(stick_after_switch) ignores it and holds still. 0 where present is 0.",
                "",
                "number",
                "-1 to 1",
            )
            for axis, sense in _AXES
        ),
        *(
            (
                f"button_{button}",
                f"Whether the {button} button was held in this tick's sample.",
                "",
                "boolean",
            )
            for button in BUTTONS
        ),
        (
            "present",
            "Whether input was arriving (0: none within the input timeout, 0.15 s: nobody at the stick, or "
            "the page or its connection stalled; the axes are then 0 and every system holds the tool). "
            "pauses counts such a tick neither as input nor as neutral.",
            "",
            "boolean",
        ),
        ("mode", "The system's mode after the tick.", "", "text", _one_of(MODE_NAMES)),
    ),
    *(_f32(f"q{j}", f"Joint {j}'s position after the tick.", "rad") for j in _JOINTS),
    *(_f32(f"qd{j}", f"Joint {j}'s velocity after the tick.", "rad/s") for j in _JOINTS),
    _f32("gripper", "The measured finger closure.", "", "number", "0 (open) to 1 (closed)"),
    _f32("gripper_command", "What the system commands the fingers.", "", "number", "0 (open), 1 (closed)"),
    *(_f32(f"pinch_{a}", f"The pinch point's {a} in the robot's base frame.", "m") for a in "xyz"),
    *(
        _f32(
            f"pinch_q{c}",
            f"The tool orientation's quaternion component {c} (wxyz, base frame; z is the pointing axis).",
        )
        for c in "wxyz"
    ),
    Column("ticks.csv", "success", "Whether the task succeeds at this tick.", "", "boolean", BOOLEAN_VALUES),
    *(
        _f32(
            f"progress_{key}",
            f"Task progress, {meaning} (empty in other tasks).",
            unit,
            kind,
            BOOLEAN_VALUES if kind == "boolean" else "",
        )
        for key, meaning, unit, kind in PROGRESS_KEYS
    ),
    Column(
        "ticks.csv",
        "progress_other",
        "Task progress under keys this codebook does not know, as a JSON object (empty: none).",
    ),
)

CODEBOOK_COLUMNS = _codebook(
    "codebook.csv",
    ("file", "The bundle's file the column is in."),
    ("column", "The column's name (its header in the file)."),
    ("meaning", "What the column holds."),
    ("unit", "The unit of its numbers (empty: none)."),
    ("type", f"How its cells are written. {TEXT_NEUTRALISED}", "", "text", _one_of(TYPES)),
    ("allowed_values", "The values it may hold (empty: any of its type)."),
)

CODEBOOK: tuple[Column, ...] = (*PARTICIPANTS, *TRIALS, *TLX, *LIKERT, *RANKINGS, *TICKS, *CODEBOOK_COLUMNS)
"""Every column of every CSV file of a bundle, file by file, in each file's order."""

FILES = tuple(dict.fromkeys(column.file for column in CODEBOOK))
"""The bundle's CSV files, in the codebook's order."""


def columns_of(file: str) -> tuple[Column, ...]:
    """The columns of ``file`` (e.g. "trials.csv"), in order."""
    found = tuple(column for column in CODEBOOK if column.file == file)
    if not found:
        raise KeyError(f"no export file {file!r}; the files: {', '.join(FILES)}")
    return found


def names_of(file: str) -> list[str]:
    """The column names of ``file``, in order."""
    return [column.name for column in columns_of(file)]
