"""Simulated participants walked through a study by the functions the real flow uses.

Each step is done as a participant's page and the trial runner do it: answers by
``complete_step``; a trial by ``start_trial``, its log stored through the Recorder,
and ``finish_trial`` with the metrics of the stored log; a tutorial's free practice
ended as abandoned before its step is completed. Everything a participant draws
comes from a generator seeded by the study's seed and their code, so a seed makes
the same demo again.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlmodel import Session

from controllers import system_identity
from scenes import make_scene
from server.demo import answers
from server.demo.answers import Person
from server.demo.motion import synthesize
from server.demo.path import PathTooLongError
from server.demo.profiles import FREE_PRACTICE_S, PRACTICE_SLOWER, Condition
from server.demo.storage import store_trial
from server.demo.tasks import motion_for
from server.demo.timeline import lay_out
from server.replay import ReplaySpec, spec_system
from server.teleop import CONTROL_DT_S, Teleoperation
from server.trials.recorder import Recorder
from server.trials.runner import ABANDONED, TrialRun, page_away
from study.participants.enrolment import derive_seed, release_slot
from study.participants.progress import complete_step, current_step, participant_plan, start_trial
from study.protocol.flow import Step, system_labels
from study.storage.tables import Participant, Study, Trial

ACTOR = "demo-study"
"""Who the audit log says made a demo study and withdrew its participant."""
DEMO_CONTACT = "nobody: a demo study's participants are simulated (pointandgo demo-study)"
"""The consent page's contact of a demo study (its links open: no real person takes part)."""
FREE_PAUSES_PER_S = 0.4
"""Pauses per second of a tutorial's free practice (the user study's rate)."""
FREE_SWITCHES_PER_S = 0.08
"""Mode switches per second of a free practice (PnG's rate in the user study, about)."""
TIMEOUT_REACH = (0.55, 0.9)
"""How far through its task a timed-out trial gets."""
INTERRUPTED_AT = (0.3, 0.7)
"""Where in its trial an interruption comes (share of the trial's ticks)."""
FREE_REACH = (0.6, 1.0)
RETRIES = 8
SLOWER = 1.2
"""A trial too short for its way within the speed cap takes this much longer..."""
NOT_AS_FAR = 0.8
"""... or, one that is not to succeed (a timeout, a free practice), gets this much less far."""


@dataclass
class Walked:
    """What the walk did: trials stored, ticks stored, and the CPU time it took [s]."""

    trials: int = 0
    ticks: int = 0
    cpu_s: float = 0.0


@dataclass
class _Participant:
    """One simulated participant while they walk: their generator and leanings, their
    time effect per (system, task), and the current block's times and workload."""

    row: Participant
    rng: np.random.Generator
    person: Person
    labels: dict[str, str]
    effects: dict[tuple[str, str], float] = field(default_factory=dict)
    block_times: dict[int, list[float]] = field(default_factory=dict)
    block_workload: dict[int, float] = field(default_factory=dict)


class Walker:
    """Walks a study's simulated participants, on one database session and Recorder."""

    def __init__(
        self,
        db: Session,
        recorder: Recorder,
        study: Study,
        conditions: dict[tuple[str, str], Condition],
        *,
        timeouts: set[tuple[str, str]],
        grace_s: float,
    ) -> None:
        self.db, self.recorder, self.study = db, recorder, study
        self.conditions = conditions
        self.timeouts = timeouts
        """(participant code, step key) of the trials that run out of time."""
        self.grace_s = grace_s
        self.walked = Walked()
        self._teleops: dict[str, Teleoperation] = {}

    def walk(self, participant: Participant, *, until: str | None = None, interrupt: bool = False) -> None:
        """Do the participant's steps up to step ``until`` (None: to the end); with
        ``interrupt``, that step's trial starts and is interrupted, and they stop there."""
        rng = np.random.default_rng(derive_seed(self.study.seed, "demo", participant.code))
        state = _Participant(participant, rng, Person.draw(rng), system_labels(participant.system_order))
        while participant.status != "finished":
            step = current_step(self.db, participant)
            if step.key == until:
                if interrupt:
                    self._trial(state, step, interrupted=True)
                return
            self._do(state, step)

    def withdraw(self, participant: Participant) -> None:
        release_slot(
            self.db,
            participant,
            "withdrawn",
            actor=ACTOR,
            reason="simulated: the participant stopped part way",
        )

    def _do(self, state: _Participant, step: Step) -> None:
        body: dict[str, Any] = {}
        rng = state.rng
        match step.kind:
            case "trial":
                self._trial(state, step)
                return
            case "tutorial":
                self._free_practice(state, step)
            case "consent":
                body = {"consent": True}
            case "about_you":
                body = answers.demographics(rng)
            case "joystick":
                body = answers.joystick(rng)
            case "tlx":
                body = self._tlx(state, step)
            case "likert":
                assert step.system is not None
                assert step.block is not None
                body = answers.likert(
                    rng, state.person, step.system, state.block_workload.get(step.block, 0.0)
                )
            case "ranking":
                body = {"order": answers.ranking(rng, state.labels)}
            case "preference":
                body = {"choice": answers.preferred(rng, state.labels)}
        complete_step(self.db, state.row, step.key, body)

    def _tlx(self, state: _Participant, step: Step) -> dict[str, int]:
        condition = self._condition(step)
        mean = 50.0 if condition.raw_tlx is None else condition.raw_tlx
        assert step.block is not None
        slowness = answers.mean_log_ratio(state.block_times.get(step.block, []), condition.time_s)
        marks = answers.tlx(state.rng, state.person, mean, slowness)
        state.block_workload[step.block] = sum(marks.values()) / len(marks) - mean
        return marks

    def _condition(self, step: Step) -> Condition:
        assert step.system is not None
        assert step.task is not None
        return self.conditions[(step.system, step.task)]

    # ---- trials -----------------------------------------------------------------

    def _trial(self, state: _Participant, step: Step, *, interrupted: bool = False) -> None:
        rng, condition = state.rng, self._condition(step)
        trial = start_trial(self.db, state.row, step.key, identify=system_identity)
        limit_s = float(trial.settings["time_limit_s"])
        timed_out = (state.row.code, step.key) in self.timeouts and not interrupted
        duration_s = limit_s if timed_out else self._duration(state, step, condition, limit_s)
        ratio = duration_s / condition.time_s
        switches = int(rng.poisson(condition.mode_switches * ratio))
        pauses = int(rng.poisson(condition.pauses * ratio))
        outcome = "timeout" if timed_out else "success"
        reach = float(rng.uniform(*TIMEOUT_REACH)) if timed_out else 1.0
        records = self._records(trial, duration_s, pauses, switches, rng, reach=reach, success=not timed_out)
        reason = None
        if interrupted:
            records = records[: int(len(records) * rng.uniform(*INTERRUPTED_AT))]
            outcome, reason = "interrupted", page_away(self.grace_s)
        elif step.trial_kind == "recorded":  # how the block went, for its questionnaires
            assert step.block is not None
            state.block_times.setdefault(step.block, []).append(duration_s)
        self._store(state, trial, records, outcome, reason)

    def _free_practice(self, state: _Participant, step: Step) -> None:
        """The tutorial's "Try it": a free practice, ended as abandoned when they go on."""
        rng = state.rng
        trial = start_trial(self.db, state.row, step.key, identify=system_identity)
        duration_s = float(rng.uniform(*FREE_PRACTICE_S))
        switches = int(rng.poisson(FREE_SWITCHES_PER_S * duration_s)) if len(trial.modes) > 1 else 0
        pauses = int(rng.poisson(FREE_PAUSES_PER_S * duration_s))
        reach = float(rng.uniform(*FREE_REACH))
        records = self._records(trial, duration_s, pauses, switches, rng, reach=reach, success=False)
        self._store(state, trial, records, "abandoned", ABANDONED)

    def _duration(self, state: _Participant, step: Step, condition: Condition, limit_s: float) -> float:
        """A completion time [s]: log-normal about the condition's mean, with the
        person's skill, their own effect in this condition and the trial's luck."""
        cv = condition.time_cv
        between, within = 0.75 * cv, 0.5 * cv
        key = (str(step.system), str(step.task))
        if key not in state.effects:
            state.effects[key] = float(state.rng.normal())
        shared = 0.7 * state.person.skill + 0.71 * state.effects[key]
        log_s = math.log(condition.time_s) - (between**2 + within**2) / 2
        log_s += between * shared + within * float(state.rng.normal())
        slower = PRACTICE_SLOWER if step.trial_kind == "practice" else 1.0
        return float(np.clip(math.exp(log_s) * slower, 0.4 * condition.time_s, 0.9 * limit_s))

    def _records(
        self,
        trial: Trial,
        duration_s: float,
        pauses: int,
        switches: int,
        rng: np.random.Generator,
        *,
        reach: float,
        success: bool,
    ) -> list[dict[str, Any]]:
        """The trial's log; a way too long to drive within the speed cap in
        ``duration_s`` takes longer (a success), or gets less far (no success)."""
        spec = ReplaySpec.of_trial(trial)
        teleop = self._teleop(spec)
        start = teleop.reset(seed=spec.seed, noise=spec.noise).as_record() | {"tick": 0}
        motion = motion_for(spec.scene, teleop.scene, spec.scene_options)
        limit_s = trial.settings["time_limit_s"]
        for _ in range(RETRIES):
            n = round(duration_s / CONTROL_DT_S) + 1
            settle = round(motion.settle_s / CONTROL_DT_S) if success else 0
            timeline = lay_out(
                n, pauses, switches, spec.modes, rng, settle_ticks=settle, end_mode=motion.end_mode
            )
            cap_m_s = float(trial.settings["linear_speed_m_s"])
            try:
                return synthesize(start, timeline, motion, rng, reach=reach, success=success, cap_m_s=cap_m_s)
            except PathTooLongError:
                if success and (limit_s is None or duration_s * SLOWER < limit_s):
                    duration_s *= SLOWER
                else:
                    reach *= NOT_AS_FAR
        raise PathTooLongError(
            f"trial {trial.id} ({trial.step_key}): no way to drive it within the speed cap"
        )

    def _teleop(self, spec: ReplaySpec) -> Teleoperation:
        """The scene and system a trial starts in (built once per kind of trial): its
        reset gives the trial's real tick 0."""
        key = json.dumps(
            [spec.scene, spec.scene_options, spec.system, spec.modes, spec.control], sort_keys=True
        )
        if key not in self._teleops:
            system = spec_system(spec)
            scene = make_scene(spec.scene, **spec.scene_options)
            self._teleops[key] = Teleoperation(scene, system, spec.control_dt_s)
        return self._teleops[key]

    def _store(
        self,
        state: _Participant,
        trial: Trial,
        records: list[dict[str, Any]],
        outcome: str,
        reason: str | None,
    ) -> None:
        spec = TrialRun.of(trial, state.labels).spec
        store_trial(self.db, self.recorder, spec, records, outcome, reason=reason)
        self.walked.trials += 1
        self.walked.ticks += len(records)


def walk_as(walker: Walker, participant: Participant, state: str) -> None:
    """Walk ``participant`` into ``state``: "finished" (to the end), "withdrawn" (a
    third of the way, then withdrawn) or "part way" (past half way, in the middle of a
    block, the trial there interrupted)."""
    withdraw_at, stop_at = stopping_points(walker.db, participant)
    if state == "finished":
        walker.walk(participant)
    elif state == "withdrawn":
        walker.walk(participant, until=withdraw_at)
        walker.withdraw(participant)
    elif state == "part way":
        walker.walk(participant, until=stop_at, interrupt=True)
    else:
        raise ValueError(f"state: finished, withdrawn or part way, got {state!r}")


def stopping_points(db: Session, participant: Participant) -> tuple[str, str]:
    """Where a participant who withdraws stops (a recorded trial a third of the way
    through) and where one left part way is (a recorded trial past half way, in a
    block they have begun)."""
    recorded = [step.key for step in participant_plan(db, participant) if step.trial_kind == "recorded"]
    return recorded[len(recorded) // 3], recorded[min(len(recorded) // 2 + 1, len(recorded) - 1)]
