"""A simulated participant's whole visit: every step of the study's flow, through the
participant API and the live trials (server/bot/trial.py), from wherever the link's
participant is (a link opened again continues at the exact step, as a person's
would).

Answers are valid, seeded and random (server/demo/answers.py draws them as the demo
study's participants answer; the workload and ratings lean with how the block's
trials went). Each step's draws come from the participant's seed and the step's
key, so a participant resumed part way answers what they would have.

What the participant knows of the systems, they learn: each system's label, in
its tutorial's free practice (a few probes of the stick: server/bot/trial.py); a
system they meet in a trial without having tried it first (no tutorial, or a
visit resumed after it) is probed at the trial's start, which costs that trial a
few seconds, as it would a person.
"""

from __future__ import annotations

import json
import sys
import time
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from server.bot.client import Api, RefusedError
from server.bot.human import Person
from server.bot.trial import INTERRUPTED, LiveTrial, TrialOutcome
from server.demo import answers
from study.protocol.questionnaires import LIKERT_ITEMS, LIKERT_POINTS

DEAD_ZONE = 0.1
"""The dead zone of the participant's stick: the one a participant has until their
joystick check sets another (study.storage.tables.DEFAULT_DEAD_ZONE, the joystick
page's flight-stick preset; the bot loads nothing of the database's), which the bot's
check keeps (it sends no mapping), so that each trial's recorded dead zone is the one
the bot's stick had."""
MAX_ATTEMPTS = 5
"""Trials of one step run at most this often (an interrupted one runs again)."""
MEAN_TLX = 50.0
"""The workload of a block whose trials took half their time limit, before the person's
leaning: the same for every system. The answers lean only with what the participant
went through (how long the block's trials took), never with the system's name: a
pilot's workload and ratings are the bot's experience, not the paper's findings."""
NEUTRAL_LIKERT = {item.key: (LIKERT_POINTS.start + LIKERT_POINTS.stop - 1) / 2 for item in LIKERT_ITEMS}
"""The middle of the Likert scale, every item: where a block of trials that took half
their time limit puts each rating, before the person's leaning."""


@dataclass
class Visit:
    """What the participant did: each step's line, and the failure that stopped them."""

    lines: list[dict[str, Any]] = field(default_factory=list)
    error: str | None = None


class SimulatedParticipant:
    """The participant of one link."""

    def __init__(
        self,
        api: Api,
        seed: int,
        *,
        speed: float = 1.0,
        sees_scene: bool = True,
        say: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        self.api, self.seed, self.sees_scene = api, seed, sees_scene
        rng = np.random.default_rng([seed, 0])
        drawn = Person.draw(rng)
        self.person = Person(
            reaction_s=drawn.reaction_s / speed,
            switch_pause_s=drawn.switch_pause_s / speed,
            phase_pause_s=drawn.phase_pause_s / speed,
            noise=drawn.noise,
        )
        self.leaning = answers.Person.draw(rng)
        self.systems: dict[str, str] = {}
        """A system's label -> what the participant has found it to be."""
        self._block_times: dict[int, list[float]] = {}
        """Block -> each recorded trial's time over half its limit."""
        self._say = say or (lambda line: None)
        self.visit = Visit()

    def _rng(self, key: str) -> np.random.Generator:
        return np.random.default_rng([self.seed, zlib.crc32(key.encode())])

    def _line(self, **line: Any) -> None:
        self.visit.lines.append(line)
        self._say(line)

    async def run(self) -> Visit:
        """Every step from where the participant is to the end (or to a refusal)."""
        try:
            state = await self.api.where()
            while state["status"] != "finished":  # a withdrawn one's link is not valid: a 404
                state = await self._do(state)
            self._line(status=state["status"], code=state["code"], api_ms=self._api_ms())
        except RefusedError as error:
            self.visit.error = str(error)
            self._line(error=str(error), api_ms=self._api_ms())
        return self.visit

    def _api_ms(self) -> dict[str, float | int]:
        """The participant API's time to answer this visit's requests [ms], and how many
        of its answers said to try again in a moment (``notices``)."""
        times = np.array(self.api.latencies_s) * 1e3
        if not len(times):
            return {"requests": 0, "notices": self.api.notices}
        p50, p95 = np.percentile(times, [50, 95])
        figures = {"requests": len(times), "p50": round(float(p50), 2), "p95": round(float(p95), 2)}
        return figures | {"notices": self.api.notices}

    def _live(self, step: dict[str, Any], key: str) -> LiveTrial:
        return LiveTrial(self.api, step, self.person, self._rng(key), sees_scene=self.sees_scene)

    async def _do(self, state: dict[str, Any]) -> dict[str, Any]:
        step = state["step"]
        key, kind = step["key"], step["kind"]
        started = time.monotonic()
        if kind == "trial":
            return await self._trial(step)
        if kind == "tutorial":
            await self._free_practice(step)
        body = self._answers(step, state["labels"])
        after = await self.api.submit(key, body)
        self._line(step=key, kind=kind, answers=body, seconds=round(time.monotonic() - started, 3))
        return after

    def _answers(self, step: dict[str, Any], labels: list[str]) -> dict[str, Any]:
        rng = self._rng(step["key"])
        match step["kind"]:
            case "consent":
                return {"consent": True}
            case "about_you":
                return answers.demographics(rng)
            case "joystick":
                return {"mapping": None}
            case "tlx":
                return answers.tlx(rng, self.leaning, MEAN_TLX, self._slowness(step))
            case "likert":
                workload = answers.WORKLOAD_PER_SLOWNESS * self._slowness(step)
                return answers.likert_around(rng, self.leaning, NEUTRAL_LIKERT, workload)
            case "ranking":
                return {"order": [str(label) for label in rng.permutation(labels)]}
            case "preference":
                return {"choice": str(rng.choice(labels))}
        return {}

    def _slowness(self, step: dict[str, Any]) -> float:
        """How slowly the block's trials went, as the mean log ratio of their times (the
        HUD's clock) to half their time limit: 0 for trials that took half of it;
        nothing known (a visit resumed after them, a trial without a limit) is 0 too."""
        return answers.mean_log_ratio(self._block_times.get(step["block"], []), 1.0)

    async def _free_practice(self, step: dict[str, Any]) -> None:
        trial = self._live(step, step["key"] + "/practice")
        outcome = await trial.run(None, DEAD_ZONE, free=True)
        if outcome.system is not None:
            self.systems[step["system"]] = outcome.system
        self._trial_line(step, outcome)

    async def _trial(self, step: dict[str, Any]) -> dict[str, Any]:
        key = step["key"]
        for attempt in range(1, MAX_ATTEMPTS + 1):
            label = step["system"]
            if label not in self.systems:  # never tried: find out first, in this trial
                probe = self._live(step, f"{key}/probe/{attempt}")
                found = await probe.run(None, DEAD_ZONE, free=True)
                self._trial_line(step, found)
                if found.system is None:  # the trial ended first: it runs again, or the step is done
                    return await self.api.where()
                self.systems[label] = found.system
            trial = self._live(step, f"{key}/{attempt}")
            outcome = await trial.run(self.systems[label], DEAD_ZONE, free=False)
            self._trial_line(step, outcome)
            if outcome.outcome != INTERRUPTED:
                limit, took = step.get("time_limit_s"), outcome.hud.get("t")
                if step["trial_kind"] == "recorded" and limit and took:
                    self._block_times.setdefault(step["block"], []).append(float(took) / (float(limit) / 2))
                return await self.api.where()
        raise RefusedError(f"step {key}: its trial was interrupted {MAX_ATTEMPTS} times")

    def _trial_line(self, step: dict[str, Any], outcome: TrialOutcome) -> None:
        line = asdict(outcome)
        line["seconds"] = round(line["seconds"], 3)
        self._line(kind=step["kind"], system_label=step["system"], task=step["task"], **line)


def print_line(line: dict[str, Any]) -> None:
    """One JSON line on standard output (``--json``)."""
    sys.stdout.write(json.dumps(line, default=str) + "\n")
    sys.stdout.flush()
