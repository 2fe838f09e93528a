"""The study's tables (SQLModel over SQLAlchemy): studies, participants, trials, their
tick logs and events, questionnaire responses and rankings; the experimenters, their
login sessions, the audit log and the notes on participants; the app instances that
serve the database, and the ends of trials one instance asks of another.

The schema changes only through Alembic (`migrations/`); nothing here creates a
table. Every row of the study's data (not the accounts, logins, audit log and
notes) carries the ``preset_version`` it was made under. Times are
timezone-aware UTC on every database (:class:`UTCDateTime`); JSON columns hold
plain JSON values and are stored whole: assign a new value to change one (an
in-place edit of a loaded list or dict is not seen by the session).
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

import sqlalchemy as sa
from sqlmodel import Field, SQLModel

NAMING_CONVENTION = {
    "ix": "ix_%(table_name)s_%(column_0_N_name)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}
"""Every constraint and index has a stable name, so that a migration (and SQLite's
batch mode, which rebuilds a table) can name the one it changes."""

SQLModel.metadata.naming_convention = NAMING_CONVENTION

PARTICIPANT_STATUSES = ("enrolled", "active", "finished", "withdrawn", "excluded")
TRIAL_KINDS = ("practice", "recorded", "free")
TRIAL_OUTCOMES = ("running", "success", "timeout", "interrupted", "abandoned", "invalidated")
EVENT_KINDS = (
    "start",
    "view_shown",
    "mode_switch",
    "gripper",
    "success",
    "timeout",
    "interrupted",
    "view",
    "slowed",
)
INSTRUMENTS = ("tlx", "likert", "demographics")
RANKING_KINDS = ("ranking", "preference")

EXPERIMENTER_NAME_MAX = 64
"""The longest experimenter name [characters]; a name is 1 to this many of
``[A-Za-z0-9._-]`` (the database checks the length, study.accounts the characters)."""
NOTE_TEXT_MAX = 2000
"""The longest note on a participant [characters]."""
CONTACT_MAX = 300
"""The longest contact on a study's consent page [characters]: a name, an e-mail
address, a telephone number and an ethics approval's reference fit in one line."""

DEFAULT_DEAD_ZONE = 0.1
"""A participant's stick dead zone before the joystick page sets one: the default of
the standard gamepad mapping in web/static/input.js (fraction of full deflection)."""


def utc_now() -> datetime:
    """The current time, timezone-aware, in UTC."""
    return datetime.now(UTC)


class UTCDateTime(sa.TypeDecorator[datetime]):
    """``DateTime(timezone=True)`` that stores UTC and always reads back aware UTC.

    SQLite has no time zone type (SQLAlchemy stores text and reads naive values);
    PostgreSQL reads ``timestamptz`` in the connection's zone. A naive value is
    refused: its zone would be a guess.
    """

    impl = sa.DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: sa.Dialect) -> datetime | None:
        if value is None:
            return None
        if value.utcoffset() is None:
            raise ValueError(f"a stored time must be timezone-aware (UTC), got the naive {value.isoformat()}")
        return value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect: sa.Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            return value.replace(tzinfo=UTC)
        return value.astimezone(UTC)


def _one_of(column: str, values: tuple[str, ...]) -> str:
    listed = ", ".join(f"'{value}'" for value in values)
    return f"{column} IN ({listed})"


def _created() -> Any:
    return Field(default_factory=utc_now, sa_type=UTCDateTime)


def _moment() -> Any:
    return Field(default=None, sa_type=UTCDateTime)


class Study(SQLModel, table=True):
    """One run of a protocol preset with its participants."""

    __tablename__ = "study"
    __table_args__ = (
        sa.CheckConstraint("next_slot >= 0", name="next_slot"),
        sa.CheckConstraint("seed >= 0", name="seed"),
    )

    id: int | None = Field(default=None, primary_key=True)
    name: str
    preset: str
    """The preset's name (study/protocol/presets/<preset>.toml)."""
    preset_version: str
    protocol: dict[str, Any] = Field(sa_type=sa.JSON)
    """The whole preset as loaded at creation: a later edit of its file changes nothing here."""
    settings: dict[str, Any] = Field(sa_type=sa.JSON)
    """alpha_deg [deg], linear_speed_m_s [m/s], angular_speed_rad_s [rad/s],
    trial_time_limit_s [s], pause_threshold_s [s], task_order ("paper" | "shuffled")."""
    seed: int = Field(sa_type=sa.BigInteger)
    """The study's seed: scene seeds and shuffles derive from it (0 ≤ seed < 2**63, BIGINT)."""
    next_slot: int = 0
    """The counterbalancing counter: the Latin-square row the next new participant gets."""
    created_at: datetime = _created()
    closed_at: datetime | None = _moment()
    demo: bool = Field(default=False, sa_column_kwargs={"server_default": sa.false()})
    """Made by ``pointandgo demo-study``: simulated participants with synthesized logs."""
    contact: str | None = Field(default=None, sa_type=sa.String(CONTACT_MAX))
    """Whom participants write to, as the consent page says it (an experimenter sets it
    in the admin pages, study.participants.consent_contact); until it is set, the
    study's links do not open."""


class Participant(SQLModel, table=True):
    """One person's place in a study: their secret link, orders, input settings and answers about them."""

    __tablename__ = "participant"
    __table_args__ = (
        sa.UniqueConstraint("study_id", "code"),
        sa.CheckConstraint(_one_of("status", PARTICIPANT_STATUSES), name="status"),
        sa.CheckConstraint("slot >= 0", name="slot"),
        sa.CheckConstraint("step >= 0", name="step"),
        sa.CheckConstraint("dead_zone >= 0 AND dead_zone < 1", name="dead_zone"),
        sa.CheckConstraint("speed_scale > 0", name="speed_scale"),
    )

    id: int | None = Field(default=None, primary_key=True)
    study_id: int = Field(foreign_key="study.id", index=True)
    preset_version: str
    code: str
    """The participant's code within the study, e.g. "P01"."""
    token: str = Field(unique=True, index=True)
    """The secret of the participant's link /p/{token} (secrets.token_urlsafe(24): 192 bits)."""
    slot: int
    """The Latin-square row handed out at enrolment (0-based)."""
    system_order: list[str] = Field(sa_type=sa.JSON)
    """Real system names in the order the participant meets them."""
    task_order: list[str] = Field(sa_type=sa.JSON)
    """Scene names in the order the participant does them."""
    dead_zone: float = DEFAULT_DEAD_ZONE
    """Stick dead zone, a fraction of full deflection in [0, 1)."""
    speed_scale: float = 1.0
    """Factor on the study's speed caps for this participant (> 0)."""
    mapping: dict[str, Any] | None = Field(default=None, sa_type=sa.JSON)
    """The joystick page's mapping of gamepad axes, buttons and keys to controls."""
    age: int | None = None
    """[years]"""
    gender: str | None = None
    handedness: str | None = None
    robot_experience: str | None = None
    joystick_experience: str | None = None
    consented_at: datetime | None = _moment()
    step: int = 0
    """Index of the current step in the participant's plan (study.protocol.flow.plan)."""
    status: str = "enrolled"
    created_at: datetime = _created()
    last_seen_at: datetime | None = _moment()
    finished_at: datetime | None = _moment()
    redo_steps: list[str] = Field(
        default_factory=list, sa_type=sa.JSON, sa_column_kwargs={"server_default": sa.text("'[]'")}
    )
    """Keys of trial steps to run again, queued by an experimenter's invalidation of a trial."""
    data_deleted_at: datetime | None = _moment()
    """When the participant's data were deleted on request (the row stays for the audit)."""


class Trial(SQLModel, table=True):
    """One run of a trial step: what was run, how it ended and its metrics.

    At most one trial per participant is running at a time; a trial has an end
    time exactly when it is no longer running.
    """

    __tablename__ = "trial"
    __table_args__ = (
        sa.UniqueConstraint("participant_id", "step_key", "attempt"),
        sa.Index(
            "ix_trial_one_running_per_participant",
            "participant_id",
            unique=True,
            sqlite_where=sa.text("outcome = 'running'"),
            postgresql_where=sa.text("outcome = 'running'"),
        ),
        sa.CheckConstraint(_one_of("kind", TRIAL_KINDS), name="kind"),
        sa.CheckConstraint(_one_of("outcome", TRIAL_OUTCOMES), name="outcome"),
        sa.CheckConstraint("(outcome = 'running') = (ended_at IS NULL)", name="ended_when_not_running"),
        sa.CheckConstraint('"index" >= 1', name="index"),
        sa.CheckConstraint("attempt >= 1", name="attempt"),
        sa.CheckConstraint("seed >= 0", name="seed"),
    )

    id: int | None = Field(default=None, primary_key=True)
    participant_id: int = Field(foreign_key="participant.id", index=True)
    preset_version: str
    step_key: str
    """The key of the plan step this trial runs (study.protocol.flow.Step.key), e.g. "b1-trial-2"."""
    block: int
    system: str
    """The real system name (never shown to the participant)."""
    task: str
    """The scene name."""
    kind: str
    index: int
    """1-based, within the block and the kind."""
    attempt: int = 1
    """1 + the earlier interrupted or invalidated runs of this step."""
    seed: int = Field(sa_type=sa.BigInteger)
    """The scene's seed (start noise and the task's randomness; 0 ≤ seed < 2**63, BIGINT)."""
    scene_options: dict[str, Any] = Field(default_factory=dict, sa_type=sa.JSON)
    modes: list[str] = Field(sa_type=sa.JSON)
    """The modes the system allows in this trial."""
    settings: dict[str, Any] = Field(sa_type=sa.JSON)
    """The control settings used (speed caps, alpha, dead zone, ...)."""
    started_at: datetime = _created()
    ended_at: datetime | None = _moment()
    outcome: str = "running"
    outcome_reason: str | None = None
    """Why a trial was interrupted, abandoned or invalidated, in words."""
    completion_time_s: float | None = None
    """[s] of simulated time, study.metrics' definition (as are the metrics below)."""
    mode_switches: int | None = None
    pauses: int | None = None
    path_length_m: float | None = None
    """[m], of the pinch point."""
    time_in_mode_s: dict[str, float] | None = Field(default=None, sa_type=sa.JSON)
    """Mode name -> [s]."""
    first_target_entry_s: float | None = None
    """[s] the rotation task only: from the start to the laser dot's first entry into the target."""
    pause_threshold_s: float | None = None
    """[s], the threshold the pauses were counted with."""
    metrics_version: int | None = None
    """study.metrics.METRICS_VERSION the metrics were counted with (1: before stalls were
    left out of the pauses; None: no metrics)."""
    ticks: int | None = None
    """Control ticks recorded (100 Hz)."""
    instance: str | None = Field(default=None, index=True)
    """The name of the app instance that runs (ran) the trial: only it records its ticks
    and ends it, until its heartbeat expires (:class:`Instance`). None: a trial from before
    migration 0010, or one no server ran (the demo study's)."""


class TickBatch(SQLModel, table=True):
    """Consecutive control ticks of one trial, encoded by study.ticklog.encode_batch."""

    __tablename__ = "tick_batch"
    __table_args__ = (
        sa.UniqueConstraint("trial_id", "seq"),
        sa.CheckConstraint("seq >= 0", name="seq"),
        sa.CheckConstraint("first_tick >= 0", name="first_tick"),
        sa.CheckConstraint("n_ticks >= 0", name="n_ticks"),
        sa.CheckConstraint("t_last >= t_first", name="t_order"),
    )

    id: int | None = Field(default=None, primary_key=True)
    trial_id: int = Field(foreign_key="trial.id")
    """Indexed by the (trial_id, seq) unique constraint."""
    preset_version: str
    seq: int
    """0-based number of the batch within the trial."""
    first_tick: int
    """0-based index in the trial of the batch's first tick."""
    n_ticks: int
    t_first: float
    """Simulated time of the first tick [s]."""
    t_last: float
    """Simulated time of the last tick [s]."""
    data: bytes = Field(sa_type=sa.LargeBinary)


class TrialEvent(SQLModel, table=True):
    """A moment of a trial: its start, its view first shown, a mode switch, the gripper, success,
    timeout, interruption, a layout of its views, wall time its session gave up (slowed)."""

    __tablename__ = "trial_event"
    __table_args__ = (sa.CheckConstraint(_one_of("kind", EVENT_KINDS), name="kind"),)

    id: int | None = Field(default=None, primary_key=True)
    trial_id: int = Field(foreign_key="trial.id", index=True)
    preset_version: str
    tick: int
    """0-based index in the trial of the tick it happened at."""
    t: float
    """Simulated time [s]."""
    kind: str
    detail: dict[str, Any] = Field(default_factory=dict, sa_type=sa.JSON)


class Response(SQLModel, table=True):
    """A submitted questionnaire: NASA-TLX, the Likert items, or the demographics."""

    __tablename__ = "response"
    __table_args__ = (
        sa.UniqueConstraint("participant_id", "step_key"),
        sa.CheckConstraint(_one_of("instrument", INSTRUMENTS), name="instrument"),
    )

    id: int | None = Field(default=None, primary_key=True)
    participant_id: int = Field(foreign_key="participant.id")
    """Indexed by the (participant_id, step_key) unique constraint."""
    preset_version: str
    step_key: str
    instrument: str
    block: int | None = None
    system: str | None = None
    """The real name of the system rated (none for the demographics)."""
    task: str | None = None
    answers: dict[str, Any] = Field(sa_type=sa.JSON)
    submitted_at: datetime = _created()


class Ranking(SQLModel, table=True):
    """The systems ranked at the end of a study, or the one preferred."""

    __tablename__ = "ranking"
    __table_args__ = (
        sa.UniqueConstraint("participant_id", "step_key"),
        sa.CheckConstraint(_one_of("kind", RANKING_KINDS), name="kind"),
    )

    id: int | None = Field(default=None, primary_key=True)
    participant_id: int = Field(foreign_key="participant.id")
    """Indexed by the (participant_id, step_key) unique constraint."""
    preset_version: str
    step_key: str
    kind: str
    systems: list[str] = Field(sa_type=sa.JSON)
    """Real system names, best first; a preference is a list of one."""
    submitted_at: datetime = _created()


class Experimenter(SQLModel, table=True):
    """A person who runs and analyses studies: an account of the admin pages."""

    __tablename__ = "experimenter"
    __table_args__ = (
        sa.CheckConstraint(f"length(name) BETWEEN 1 AND {EXPERIMENTER_NAME_MAX}", name="name_length"),
    )

    id: int | None = Field(default=None, primary_key=True)
    name: str = Field(unique=True)
    """The login name: 1 to 64 of [A-Za-z0-9._-]."""
    password_hash: str
    """The password's argon2id hash in PHC string form (never the password)."""
    created_at: datetime = _created()
    disabled_at: datetime | None = _moment()
    """When the account was disabled; a disabled account cannot log in."""
    last_login_at: datetime | None = _moment()


class AdminSession(SQLModel, table=True):
    """A login: the admin cookie's random secret is known here only by its SHA-256."""

    __tablename__ = "admin_session"

    id: int | None = Field(default=None, primary_key=True)
    experimenter_id: int = Field(foreign_key="experimenter.id", index=True)
    token_hash: str = Field(unique=True)
    """SHA-256 (hex) of the cookie's secret: a stolen database opens no session."""
    csrf_token: str
    """The secret every state-changing request of this session must carry."""
    created_at: datetime = _created()
    expires_at: datetime = Field(sa_type=UTCDateTime)
    last_seen_at: datetime = _created()
    revoked_at: datetime | None = _moment()
    """When the session was logged out (or otherwise ended before its expiry)."""
    address: str | None = None
    """The client's address at login, as the server saw it."""


class AuditEntry(SQLModel, table=True):
    """One experimenter action (who, when, what, before and after): append-only.

    Triggers on both databases refuse an UPDATE or DELETE of a row. ``participant_id``
    and ``trial_id`` have no foreign key: deleting a participant's data must not take
    its audit with it.
    """

    __tablename__ = "audit_entry"
    __table_args__ = (sa.CheckConstraint("length(action) >= 1", name="action"),)

    id: int | None = Field(default=None, primary_key=True)
    at: datetime = _created()
    experimenter_id: int | None = Field(default=None, foreign_key="experimenter.id")
    """The acting account; null for the command line and the demo study."""
    actor: str
    """Who acted, as text: the experimenter's name, "cli:<user>" or "demo-study"."""
    action: str
    """A dotted verb: study.create, participant.withdraw, trial.invalidate, login, ..."""
    study_id: int | None = Field(default=None, foreign_key="study.id", index=True)
    participant_id: int | None = None
    participant_code: str | None = None
    trial_id: int | None = None
    before: dict[str, Any] | None = Field(default=None, sa_type=sa.JSON)
    after: dict[str, Any] | None = Field(default=None, sa_type=sa.JSON)
    reason: str | None = None


class ParticipantNote(SQLModel, table=True):
    """An experimenter's note on a participant."""

    __tablename__ = "participant_note"
    __table_args__ = (sa.CheckConstraint(f"length(text) BETWEEN 1 AND {NOTE_TEXT_MAX}", name="text_length"),)

    id: int | None = Field(default=None, primary_key=True)
    participant_id: int = Field(foreign_key="participant.id", index=True)
    experimenter_id: int | None = Field(default=None, foreign_key="experimenter.id")
    author: str
    """Who wrote it, as text (an experimenter's name, or "cli:<user>")."""
    text: str
    created_at: datetime = _created()


INSTANCE_NAME_MAX = 63
"""The longest instance name [characters]: a DNS label, so that a proxy can reach the
instance by it (server/instances/names.py checks the characters)."""


class Instance(SQLModel, table=True):
    """An app instance serving the database, while it runs: it writes its heartbeat every
    few seconds, and one whose heartbeat is older than the expiry is gone. A stopped
    instance deletes its row; a killed one leaves it to expire."""

    __tablename__ = "instance"
    __table_args__ = (sa.CheckConstraint(f"length(name) BETWEEN 1 AND {INSTANCE_NAME_MAX}", name="name"),)

    name: str = Field(primary_key=True)
    run: str
    """Random, one per start of the instance: which run of that name wrote the row."""
    key_check: str
    """An HMAC of a fixed text with the instance's secret key: instances that share
    trials must share the key (each signs its trials' session tokens with it)."""
    started_at: datetime = _created()
    heartbeat_at: datetime = _created()


TRIAL_END_REQUESTS = ("abandoned", "interrupted")


class TrialEndRequest(SQLModel, table=True):
    """The end of a running trial, asked of the instance that runs it by another (a
    participant's request or an experimenter's action that reached another instance). The
    owner ends the trial within a heartbeat and deletes the request."""

    __tablename__ = "trial_end_request"
    __table_args__ = (sa.CheckConstraint(_one_of("outcome", TRIAL_END_REQUESTS), name="outcome"),)

    trial_id: int = Field(foreign_key="trial.id", primary_key=True)
    outcome: str
    reason: str
    asked_by: str
    """The instance that asked."""
    asked_at: datetime = _created()
