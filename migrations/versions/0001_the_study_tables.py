"""The study's tables: studies, participants, trials, tick batches, trial events,
questionnaire responses and rankings (study/storage/tables.py as of issue 9).

Revision ID: 0001
Revises: (none: the first migration)
Created: 2026-12-16
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0001"
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "study",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(), nullable=False),
        sa.Column("preset", sa.String(), nullable=False),
        sa.Column("preset_version", sa.String(), nullable=False),
        sa.Column("protocol", sa.JSON(), nullable=False),
        sa.Column("settings", sa.JSON(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("next_slot", sa.Integer(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("closed_at", sa.DateTime(timezone=True), nullable=True),
        sa.CheckConstraint("next_slot >= 0", name=op.f("ck_study_next_slot")),
        sa.CheckConstraint("seed >= 0", name=op.f("ck_study_seed")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_study")),
    )
    op.create_table(
        "participant",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("study_id", sa.Integer(), nullable=False),
        sa.Column("preset_version", sa.String(), nullable=False),
        sa.Column("code", sa.String(), nullable=False),
        sa.Column("token", sa.String(), nullable=False),
        sa.Column("slot", sa.Integer(), nullable=False),
        sa.Column("system_order", sa.JSON(), nullable=False),
        sa.Column("task_order", sa.JSON(), nullable=False),
        sa.Column("dead_zone", sa.Float(), nullable=False),
        sa.Column("speed_scale", sa.Float(), nullable=False),
        sa.Column("mapping", sa.JSON(), nullable=True),
        sa.Column("age", sa.Integer(), nullable=True),
        sa.Column("gender", sa.String(), nullable=True),
        sa.Column("handedness", sa.String(), nullable=True),
        sa.Column("robot_experience", sa.String(), nullable=True),
        sa.Column("joystick_experience", sa.String(), nullable=True),
        sa.Column("consented_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("step", sa.Integer(), nullable=False),
        sa.Column("status", sa.String(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("last_seen_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("finished_at", sa.DateTime(timezone=True), nullable=True),
        sa.CheckConstraint(
            "status IN ('enrolled', 'active', 'finished', 'withdrawn', 'excluded')",
            name=op.f("ck_participant_status"),
        ),
        sa.CheckConstraint("dead_zone >= 0 AND dead_zone < 1", name=op.f("ck_participant_dead_zone")),
        sa.CheckConstraint("slot >= 0", name=op.f("ck_participant_slot")),
        sa.CheckConstraint("speed_scale > 0", name=op.f("ck_participant_speed_scale")),
        sa.CheckConstraint("step >= 0", name=op.f("ck_participant_step")),
        sa.ForeignKeyConstraint(["study_id"], ["study.id"], name=op.f("fk_participant_study_id_study")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_participant")),
        sa.UniqueConstraint("study_id", "code", name=op.f("uq_participant_study_id_code")),
    )
    op.create_index(op.f("ix_participant_study_id"), "participant", ["study_id"], unique=False)
    op.create_index(op.f("ix_participant_token"), "participant", ["token"], unique=True)
    op.create_table(
        "ranking",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("participant_id", sa.Integer(), nullable=False),
        sa.Column("preset_version", sa.String(), nullable=False),
        sa.Column("step_key", sa.String(), nullable=False),
        sa.Column("kind", sa.String(), nullable=False),
        sa.Column("systems", sa.JSON(), nullable=False),
        sa.Column("submitted_at", sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint("kind IN ('ranking', 'preference')", name=op.f("ck_ranking_kind")),
        sa.ForeignKeyConstraint(
            ["participant_id"], ["participant.id"], name=op.f("fk_ranking_participant_id_participant")
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_ranking")),
        sa.UniqueConstraint("participant_id", "step_key", name=op.f("uq_ranking_participant_id_step_key")),
    )
    op.create_table(
        "response",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("participant_id", sa.Integer(), nullable=False),
        sa.Column("preset_version", sa.String(), nullable=False),
        sa.Column("step_key", sa.String(), nullable=False),
        sa.Column("instrument", sa.String(), nullable=False),
        sa.Column("block", sa.Integer(), nullable=True),
        sa.Column("system", sa.String(), nullable=True),
        sa.Column("task", sa.String(), nullable=True),
        sa.Column("answers", sa.JSON(), nullable=False),
        sa.Column("submitted_at", sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint(
            "instrument IN ('tlx', 'likert', 'demographics')", name=op.f("ck_response_instrument")
        ),
        sa.ForeignKeyConstraint(
            ["participant_id"], ["participant.id"], name=op.f("fk_response_participant_id_participant")
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_response")),
        sa.UniqueConstraint("participant_id", "step_key", name=op.f("uq_response_participant_id_step_key")),
    )
    op.create_table(
        "trial",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("participant_id", sa.Integer(), nullable=False),
        sa.Column("preset_version", sa.String(), nullable=False),
        sa.Column("step_key", sa.String(), nullable=False),
        sa.Column("block", sa.Integer(), nullable=False),
        sa.Column("system", sa.String(), nullable=False),
        sa.Column("task", sa.String(), nullable=False),
        sa.Column("kind", sa.String(), nullable=False),
        sa.Column("index", sa.Integer(), nullable=False),
        sa.Column("attempt", sa.Integer(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("scene_options", sa.JSON(), nullable=False),
        sa.Column("modes", sa.JSON(), nullable=False),
        sa.Column("settings", sa.JSON(), nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("ended_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("outcome", sa.String(), nullable=False),
        sa.Column("outcome_reason", sa.String(), nullable=True),
        sa.Column("completion_time_s", sa.Float(), nullable=True),
        sa.Column("mode_switches", sa.Integer(), nullable=True),
        sa.Column("pauses", sa.Integer(), nullable=True),
        sa.Column("path_length_m", sa.Float(), nullable=True),
        sa.Column("time_in_mode_s", sa.JSON(), nullable=True),
        sa.Column("pause_threshold_s", sa.Float(), nullable=True),
        sa.Column("ticks", sa.Integer(), nullable=True),
        sa.CheckConstraint(
            "(outcome = 'running') = (ended_at IS NULL)", name=op.f("ck_trial_ended_when_not_running")
        ),
        sa.CheckConstraint("kind IN ('practice', 'recorded', 'free')", name=op.f("ck_trial_kind")),
        sa.CheckConstraint(
            "outcome IN ('running', 'success', 'timeout', 'interrupted', 'abandoned', 'invalidated')",
            name=op.f("ck_trial_outcome"),
        ),
        sa.CheckConstraint('"index" >= 1', name=op.f("ck_trial_index")),
        sa.CheckConstraint("attempt >= 1", name=op.f("ck_trial_attempt")),
        sa.CheckConstraint("seed >= 0", name=op.f("ck_trial_seed")),
        sa.ForeignKeyConstraint(
            ["participant_id"], ["participant.id"], name=op.f("fk_trial_participant_id_participant")
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_trial")),
        sa.UniqueConstraint(
            "participant_id", "step_key", "attempt", name=op.f("uq_trial_participant_id_step_key_attempt")
        ),
    )
    op.create_index(
        "ix_trial_one_running_per_participant",
        "trial",
        ["participant_id"],
        unique=True,
        sqlite_where=sa.text("outcome = 'running'"),
        postgresql_where=sa.text("outcome = 'running'"),
    )
    op.create_index(op.f("ix_trial_participant_id"), "trial", ["participant_id"], unique=False)
    op.create_table(
        "tick_batch",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("trial_id", sa.Integer(), nullable=False),
        sa.Column("preset_version", sa.String(), nullable=False),
        sa.Column("seq", sa.Integer(), nullable=False),
        sa.Column("first_tick", sa.Integer(), nullable=False),
        sa.Column("n_ticks", sa.Integer(), nullable=False),
        sa.Column("t_first", sa.Float(), nullable=False),
        sa.Column("t_last", sa.Float(), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
        sa.CheckConstraint("first_tick >= 0", name=op.f("ck_tick_batch_first_tick")),
        sa.CheckConstraint("n_ticks >= 0", name=op.f("ck_tick_batch_n_ticks")),
        sa.CheckConstraint("seq >= 0", name=op.f("ck_tick_batch_seq")),
        sa.CheckConstraint("t_last >= t_first", name=op.f("ck_tick_batch_t_order")),
        sa.ForeignKeyConstraint(["trial_id"], ["trial.id"], name=op.f("fk_tick_batch_trial_id_trial")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_tick_batch")),
        sa.UniqueConstraint("trial_id", "seq", name=op.f("uq_tick_batch_trial_id_seq")),
    )
    op.create_table(
        "trial_event",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("trial_id", sa.Integer(), nullable=False),
        sa.Column("preset_version", sa.String(), nullable=False),
        sa.Column("tick", sa.Integer(), nullable=False),
        sa.Column("t", sa.Float(), nullable=False),
        sa.Column("kind", sa.String(), nullable=False),
        sa.Column("detail", sa.JSON(), nullable=False),
        sa.CheckConstraint(
            "kind IN ('start', 'mode_switch', 'gripper', 'success', 'timeout', 'interrupted')",
            name=op.f("ck_trial_event_kind"),
        ),
        sa.ForeignKeyConstraint(["trial_id"], ["trial.id"], name=op.f("fk_trial_event_trial_id_trial")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_trial_event")),
    )
    op.create_index(op.f("ix_trial_event_trial_id"), "trial_event", ["trial_id"], unique=False)


def downgrade() -> None:
    """Drops every table: all the study's data goes with them (back up first)."""
    for table in ("trial_event", "tick_batch", "trial", "response", "ranking", "participant", "study"):
        op.drop_table(table)
