"""A participant's input settings, as an experimenter sets them: the stick's dead zone,
the speed scale and the mapping of their joystick. They apply from the participant's
next trial (a trial's settings are fixed when it starts, ``Trial.settings``)."""

from __future__ import annotations

import math
from typing import Any

from sqlmodel import Session

from study.accounts.audit import record
from study.errors import AnswerError
from study.participants.actions import ActionError, Actor, hold_participant, refuse_if_deleted
from study.participants.enrolment import LEFT_STATUSES
from study.participants.participant_state import study_of
from study.participants.steps import check_dead_zone, check_mapping
from study.protocol.presets import MAX_ANGULAR_SPEED_RAD_S, MAX_LINEAR_SPEED_M_S
from study.storage.tables import Participant
from study.storage.transaction import committed


def set_input_settings(
    session: Session,
    participant: Participant,
    *,
    dead_zone: float,
    speed_scale: float,
    mapping: dict[str, Any] | None,
    actor: Actor,
) -> Participant:
    """Set the participant's ``dead_zone`` (a fraction of full deflection, 0 to
    ``MAX_DEAD_ZONE``, checked as the joystick step checks it), ``speed_scale`` (> 0;
    the study's speed caps are multiplied by it, and may not pass the arm's
    ``MAX_ANGULAR_SPEED_RAD_S`` and ``MAX_LINEAR_SPEED_M_S``) and ``mapping`` (the
    joystick page's, or None for its default; its shape is checked by the web layer,
    as the joystick step's is; its ``deadZone`` is set to ``dead_zone`` so that both
    agree). Audited as
    ``participant.input_settings`` with the values before and after."""
    with committed(session):
        hold_participant(session, participant)
        refuse_if_deleted(participant)
        if participant.status in LEFT_STATUSES:
            raise ActionError(f"participant {participant.code} is {participant.status}: their settings stay")
        try:
            checked_dead_zone = check_dead_zone(dead_zone)
            checked_mapping = check_mapping(mapping)
        except AnswerError as error:
            raise ActionError(str(error)) from None
        settings = study_of(session, participant).settings
        angular, linear = settings["angular_speed_rad_s"], settings["linear_speed_m_s"]
        top_scale = min(MAX_ANGULAR_SPEED_RAD_S / angular, MAX_LINEAR_SPEED_M_S / linear)
        if (
            isinstance(speed_scale, bool)
            or not isinstance(speed_scale, int | float)
            or not math.isfinite(speed_scale)
            or not 0 < speed_scale <= top_scale
        ):
            raise ActionError(
                f"speed_scale: a number above 0 and at most {top_scale:.3g} (the study's speed caps,"
                f" {angular:g} rad/s and {linear:g} m/s, times it may not pass the arm's"
                f" {MAX_ANGULAR_SPEED_RAD_S:g} rad/s and {MAX_LINEAR_SPEED_M_S:g} m/s), got {speed_scale!r}"
            )
        if checked_mapping is not None:
            checked_mapping = {**checked_mapping, "deadZone": checked_dead_zone}
        before = _settings(participant)
        participant.dead_zone = checked_dead_zone
        participant.speed_scale = float(speed_scale)
        participant.mapping = checked_mapping
        after = _settings(participant)
        session.add(participant)
        if after != before:
            record(
                session,
                actor=actor,
                action="participant.input_settings",
                study_id=participant.study_id,
                participant=participant,
                before=before,
                after=after,
            )
    return participant


def _settings(participant: Participant) -> dict[str, Any]:
    return {
        "dead_zone": participant.dead_zone,
        "speed_scale": participant.speed_scale,
        "mapping": participant.mapping,
    }
