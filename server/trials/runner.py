"""Study trials at run time: one live session per running trial, from its start to its stored end.

The runner starts a participant's current trial step (study.participants.progress.start_trial
makes the Trial row: scene, options, system, modes, seed, control settings and
time limit) in a live session of its own, and hands the session's tick batches
to the Recorder. When the session says the trial is over (success, or the
time limit), the runner flushes the Recorder, computes the metrics from the
stored log (study.metrics.trial_metrics, the study's pause threshold), stores
the end (study.participants.progress.finish_trial, which moves the participant on) and
only then closes the session: a page that goes on when its socket closes
finds its next step.

A trial is interrupted, and its step runs again as attempt + 1, when its
session's process ends or stops responding, when its page has had no input
socket open for Settings.trial_reconnect_grace_s (:meth:`TrialRunner.watch`), when
its clock has not started (its page's 3D view never drew) within
Settings.trial_view_timeout_s, and when the server stops; trials a killed instance left running are
interrupted when it starts again (:meth:`TrialRunner.interrupt_left_running`), or by another
instance once its heartbeat has expired (:meth:`TrialRunner.sync`).

Several app instances may share a database (server/instances/). A trial belongs to the
instance that runs it (``Trial.instance``): a start that reaches another instance while
the owner lives is told where the trial runs (:class:`RunsElsewhere`: its session's token,
which names the owner), and an end asked on another instance (a tutorial's Continue, an
experimenter's withdrawal) is asked of the owner through the database, which ends it
within a heartbeat.

Every database write happens in the web server's process. The session's end
arrives on its reader thread, which must not block: it is queued, and the
runner's own thread stores the ends, one at a time. Only the owner records a trial's
ticks and stores its end, unless it is gone.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
from typing import Any

import sqlalchemy as sa
from sqlmodel import Session, col, select

from controllers import ControlSettings, system_identity
from server.instances.registry import InstanceRegistry
from server.instances.signing import trial_session_token
from server.live.errors import SessionError, UnknownSessionError
from server.live.session import LiveSession
from server.live.sessions import LiveSessions
from server.live.trial_log import Ticks, TrialEnded, TrialSpec
from server.settings import Settings
from server.trials.recorder import RETRY_FIRST_S, RETRY_MAX_S, TRANSIENT, Recorder
from study.metrics import MetricsError, TrialMetrics, trial_metrics
from study.participants.progress import (
    finish_trial,
    interrupt_running,
    participant_by_token,
    running_trial,
    start_trial,
)
from study.participants.trials import ask_end, end_requests, guides_shown
from study.protocol.flow import system_labels
from study.storage.tables import TickBatch, Trial
from study.ticklog import TickLogError, records_of

log = logging.getLogger(__name__)

TRIAL_CLOSINGS = {
    "success": "Task done: this run has ended.",
    "timeout": "Time is up: this run has ended.",
    "abandoned": "This practice has ended.",
    "interrupted": "This run was stopped before its end; it will start again.",
}
"""Why a trial's session closes, by the trial's outcome: its page is told (a finished
trial's once its end is stored, and the page goes on; an interrupted one's first)."""
NOT_STORED = "its end could not be stored while its live session ran (it has ended since)"
SERVER_STOPPED = "the server stopped while the trial ran"
SERVER_RESTARTED = "the server was restarted while the trial ran (it had stopped or been killed)"
ABANDONED = "the participant went on before ending the free practice"
STORE_PATIENCE_S = 120.0
"""How long the runner's thread of endings waits for the database to answer again
(restarted, its connections cut) before it gives a trial's end up: the trial stays
running in the database, and the next start interrupts it. A round figure above the
time a PostgreSQL server takes to restart (seconds), below a participant's patience
with a page that says "Saving..."; an end stored in a request's thread or at shutdown
waits only FLUSH_TIMEOUT_S."""
FLUSH_TIMEOUT_S = 5.0
"""Longest single wait for the Recorder's commit of a trial's last batches (it commits
within a second). Once the patience is over, the end is stored without metrics: the
stored log may lack its last batches then, and metrics of its first part would pass for
the trial's."""
CONTROL_FIELDS = tuple(field.name for field in dataclass_fields(ControlSettings))
"""What of a Trial's settings the control system takes (alpha, the speed caps)."""
ENDED_KEPT = 4096
"""Sessions of ended trials remembered with their label and outcome (a page that
is told why its trial's socket closed, or reloads its HUD late, still gets them)."""


def instance_gone(name: str) -> str:
    """Why a trial whose instance stopped answering was interrupted (by another instance)."""
    return f"the app instance {name!r} that ran it stopped answering (its heartbeat expired)"


def page_away(grace_s: float) -> str:
    """Why a trial whose page left for longer than ``grace_s`` [s] was interrupted."""
    return f"the page had no input connection for more than {grace_s:g} s"


def view_not_shown(timeout_s: float) -> str:
    """Why a trial whose page's 3D view did not draw within ``timeout_s`` [s] was interrupted."""
    return f"its page's 3D view was not shown within {timeout_s:g} s of its start (its clock never started)"


def session_ended(why: str) -> str:
    """Why a trial whose session ended by itself (``why``: the session's words) was interrupted."""
    return f"its live session ended: {why}"


def start_failed(error: Exception) -> str:
    return f"its live session could not start: {error}"


STATES_TO_SETTLE = 4
"""Looks a start takes at a running trial before it runs: waiting out an end being
stored, storing one that could not be (or one of an instance that is gone), then the
new attempt."""


class RunsElsewhere(Exception):  # noqa: N818 (not an error: the answer is elsewhere)
    """The participant's trial runs on another instance, which lives: its page connects
    there, through its session's ``token`` (which names the owner)."""

    def __init__(self, trial_id: int, owner: str, token: str) -> None:
        super().__init__(f"trial {trial_id} runs on instance {owner!r}")
        self.trial_id, self.owner, self.token = trial_id, owner, token


ASKED_END_POLL_S = 0.1
"""How often an end asked of another instance is looked for [s]."""
ASKED_END_SLACK_S = 5.0
"""How much longer than an instance's expiry an end asked of it is waited for [s]: it
ends the trial within a heartbeat, or it is gone and the trial is ended here."""


@dataclass(frozen=True)
class TrialRun:
    """What a live session needs of a Trial row (read while its database session is
    open), and the label of its system."""

    trial_id: int
    step_key: str
    task: str
    system: str
    label: str
    modes: tuple[str, ...]
    scene_options: dict[str, Any]
    control: dict[str, float]
    """The ControlSettings fields among the trial's settings (alpha, the speed caps)."""
    spec: TrialSpec

    @classmethod
    def of(cls, trial: Trial, labels: dict[str, str]) -> TrialRun:
        assert trial.id is not None  # a stored row
        settings = trial.settings
        return cls(
            trial_id=trial.id,
            step_key=trial.step_key,
            task=trial.task,
            system=trial.system,
            label=labels[trial.system],
            modes=tuple(trial.modes),
            scene_options=dict(trial.scene_options),
            control={name: settings[name] for name in CONTROL_FIELDS if name in settings},
            spec=TrialSpec(
                trial.id,
                trial.seed,
                settings["start_noise"],
                settings["time_limit_s"],
                guides=guides_shown(settings),
            ),
        )


@dataclass
class SessionTrial:
    """What the web side may know of the trial a session runs: its label (never
    the system's name) and, once stored, how the trial ended."""

    trial_id: int
    label: str
    outcome: str | None = None


@dataclass
class LiveTrial:
    """A running trial and its session (None while the session starts)."""

    trial_id: int
    participant_token: str
    session: LiveSession | None = None
    opened_s: float = 0.0
    """When its session started (time.monotonic() [s]): its view has the view timeout from then."""
    away_since_s: float | None = None
    """Since when no page's socket to its session is open (time.monotonic() [s]; None: one is).
    A new trial's page has the grace to connect from when its session runs."""
    ready: threading.Event = field(default_factory=threading.Event)
    """Set once its session has started (or failed to): an end waits for it."""
    ending: bool = False
    """Someone is storing its end (the first to claim it; later ends are dropped)."""
    ended: threading.Event = field(default_factory=threading.Event)
    """Set once its end is stored (or storing it failed) and its session closed."""


@dataclass(frozen=True)
class Ending:
    """A trial's end to store: its ``outcome``, and for an interruption the ``reason``,
    or ``session_ended``: the session ended by itself (its own words give the reason)."""

    trial_id: int
    outcome: str
    reason: str | None = None
    session_ended: bool = False
    foreign: bool = False
    """A trial of another instance, which is gone: stored here, with no session of ours."""


class TrialRunner:
    """Starts, records and ends the study trials of a server. Thread-safe."""

    def __init__(
        self,
        sessions: LiveSessions,
        engine: sa.Engine,
        recorder: Recorder,
        settings: Settings,
        here: InstanceRegistry,
    ) -> None:
        self._sessions = sessions
        self._here = here
        self._engine = engine
        self._recorder = recorder
        self._grace_s = settings.trial_reconnect_grace_s
        self._view_timeout_s = settings.trial_view_timeout_s
        self._lock = threading.Lock()
        self._live: dict[int, LiveTrial] = {}  # by trial id
        self._by_session: OrderedDict[str, SessionTrial] = OrderedDict()  # by session token
        self._opened: set[int] = set()  # trials a session was opened for (never opened twice)
        self._starts: dict[str, threading.Lock] = {}  # one start at a time per participant
        self._endings: queue.SimpleQueue[Ending | None] = queue.SimpleQueue()
        self._alive: set[str] = {here.name}  # the instances alive at the last heartbeat
        self._foreign: set[int] = set()  # trials of gone instances whose end is queued
        self._worker = threading.Thread(target=self._store_endings, name="trial-ends", daemon=True)
        self._worker.start()

    # ---- the participant's side -------------------------------------------------

    def start(self, participant_token: str, key: str) -> LiveSession:
        """The live session of the participant's current trial step ``key``: the one
        running, else a new trial's. Blocks while a session starts (a fraction of a
        second). Raises what study.participants.progress raises (unknown link, wrong step, a step
        that has no trial) and SessionError when no session can be opened."""
        with self._start_lock(participant_token):
            if self.live(participant_token) is None:
                self._refuse_if_elsewhere(participant_token)
                self._require_room()
            run = self._trial_to_run(participant_token, key)
            with self._lock:
                live = self._live.get(run.trial_id)
            if live is not None and live.session is not None:
                return live.session
            return self._open(participant_token, run)

    def live(self, participant_token: str) -> LiveSession | None:
        """The session of the participant's running trial, if it runs here."""
        with self._lock:
            for live in self._live.values():
                if live.participant_token == participant_token and not live.ending:
                    return live.session
        return None

    def abandon(self, participant_token: str, reason: str = ABANDONED) -> None:
        """End the participant's running trial as abandoned, for ``reason`` (by default:
        they went on from a tutorial's free practice; an experimenter's action gives its
        own); returns once its end is stored. A trial another instance runs is asked of it
        (and ended here if it goes away meanwhile)."""
        with self._lock:
            running = [t for t in self._live.values() if t.participant_token == participant_token]
        for live in running:
            self._end(Ending(live.trial_id, "abandoned", reason), patience_s=0.0)  # a request waits
            live.ended.wait()  # also when its end was being stored already
        if not running:
            self._abandon_elsewhere(participant_token, reason)

    def _abandon_elsewhere(self, participant_token: str, reason: str) -> None:
        deadline = time.monotonic() + self._here.expiry.total_seconds() + ASKED_END_SLACK_S
        asked: int | None = None  # the trial whose end was asked
        while True:
            with Session(self._engine) as db:
                trial = _running_trial_of(db, participant_token)
                if trial is None or trial.id is None or trial.instance == self._here.name:
                    return  # none runs, or ours has ended meanwhile
                owner = trial.instance
                if owner is None or not self._may_run(db, owner):
                    break  # nobody runs it: it is ended here
                if asked != trial.id and ask_end(db, trial.id, "abandoned", reason, asked_by=self._here.name):
                    asked = trial.id
            if time.monotonic() > deadline:
                raise SessionError(f"instance {owner!r} that runs the trial did not end it; please try again")
            time.sleep(ASKED_END_POLL_S)
        self._store(trial.id, "abandoned", reason, live=None, patience_s=0.0)

    def session_token(self, trial: Trial | None) -> str | None:
        """The token of the live session that runs ``trial`` (a running trial's row read
        just now): here, or on another instance that lives; None when none runs it."""
        if not self.runs(trial):
            return None
        assert trial is not None
        assert trial.id is not None
        assert trial.instance is not None
        if trial.instance == self._here.name:
            with self._lock:
                live = self._live.get(trial.id)
            return None if live is None or live.session is None else live.session.token
        return trial_session_token(trial.instance, self._here.key, trial.id)

    def runs(self, trial: Trial | None) -> bool:
        """Whether the running trial ``trial`` (a row read just now) has a live session:
        here, or on another instance that lives (its heartbeat read at most a heartbeat ago)."""
        if trial is None or trial.id is None or trial.outcome != "running":
            return False
        if trial.instance == self._here.name:
            with self._lock:
                live = self._live.get(trial.id)
            return live is not None and not live.ending
        return trial.instance is not None and trial.instance in self.alive_elsewhere()

    def alive_elsewhere(self) -> set[str]:
        """The other instances alive at the last heartbeat."""
        return self._alive - {self._here.name}

    def owner_of(self, trial: Trial) -> str:
        """The instance whose session shows the running ``trial``: its owner if that lives,
        else this one (which then has nothing to show)."""
        if trial.instance is not None and trial.instance in self.alive_elsewhere():
            return trial.instance
        return self._here.name

    def label_for(self, session_token: str) -> str | None:
        """The label ("System A") of the system a study trial's session runs, or None
        for a session that is not a study trial's (the sandbox keeps real names)."""
        with self._lock:
            known = self._by_session.get(session_token)
        return None if known is None else known.label

    def stored_outcome(self, session_token: str) -> str | None:
        """How the session's trial ended, once that is stored (None before, and for
        sessions that are not a study trial's)."""
        with self._lock:
            known = self._by_session.get(session_token)
        return None if known is None else known.outcome

    # ---- the session's side (its reader thread) -----------------------------------

    def on_ticks(self, batch: Ticks) -> None:
        self._recorder.put(batch)

    def on_trial_end(self, ended: TrialEnded) -> None:
        self._endings.put(Ending(ended.trial_id, ended.outcome))

    # ---- the server's side ------------------------------------------------------

    def watch(self, present: Callable[[str], bool], now_s: float | None = None) -> None:
        """Interrupt (in the runner's thread) every trial whose session has ended or
        hangs, whose page has been away (no input socket open) for the grace, or whose
        clock has not started (no view shown, no input) within the view timeout;
        ``present(token)`` says whether a page's socket to a session is open now. A page
        that is there but sends nothing (its 3D view loading) is never away: without
        input a trial ends only by its own rules, its time limit. Never blocks: call it often."""
        now_s = time.monotonic() if now_s is None else now_s
        with self._lock:
            running = [live for live in self._live.values() if live.session is not None and not live.ending]
        for live in running:
            session = live.session
            assert session is not None
            if session.ended:
                self._endings.put(Ending(live.trial_id, "interrupted", session_ended=True))
            elif not session.state()["started"] and now_s - live.opened_s > self._view_timeout_s:
                self._endings.put(Ending(live.trial_id, "interrupted", view_not_shown(self._view_timeout_s)))
            elif present(session.token):
                live.away_since_s = None
            elif live.away_since_s is None:
                live.away_since_s = now_s
            elif now_s - live.away_since_s > self._grace_s:
                self._endings.put(Ending(live.trial_id, "interrupted", page_away(self._grace_s)))

    def interrupt_left_running(self) -> int:
        """At start: the trials this instance's earlier run left running, and those of a
        server from before instances (none recorded), were cut off with it; each is
        interrupted. Returns how many were. Another instance's are left to :meth:`sync`,
        which judges whether that instance is gone."""
        with Session(self._engine) as db:
            self._alive = self._here.alive(db)
            count = interrupt_running(db, SERVER_RESTARTED, instance=self._here.name)
        if count:
            log.warning("%d trial(s) left running by a stopped server were interrupted", count)
        return count

    def sync(self) -> None:
        """Every heartbeat: end the trials here whose end another instance asked for, close
        those another instance ended (this one was deemed gone while it stalled), and, once
        this instance may judge (:meth:`InstanceRegistry.judges`), interrupt the trials of
        instances that are gone. The ends are stored by the runner's thread."""
        with self._lock:
            here = [trial_id for trial_id, live in self._live.items() if not live.ending]
        with Session(self._engine) as db:
            self._alive = alive = self._here.alive(db)
            for asked in end_requests(db, here):
                self._endings.put(Ending(asked.trial_id, asked.outcome, asked.reason))
            if here:
                query = select(Trial.id).where(col(Trial.id).in_(here), col(Trial.outcome) != "running")
                for ended_id in db.exec(query):
                    assert ended_id is not None
                    self._endings.put(Ending(ended_id, "interrupted", "another instance ended it"))
            if not self._here.judges():
                return
            gone = db.exec(
                select(Trial.id, Trial.instance).where(
                    col(Trial.outcome) == "running",
                    col(Trial.instance).is_not(None),
                    col(Trial.instance).not_in(list(alive)),
                )
            ).all()
        for trial_id, owner in gone:
            assert trial_id is not None
            assert owner is not None
            with self._lock:
                if trial_id in self._foreign:
                    continue  # queued already
                self._foreign.add(trial_id)
            log.warning("trial %d: its instance %s is gone; interrupted here", trial_id, owner)
            self._endings.put(Ending(trial_id, "interrupted", instance_gone(owner), foreign=True))
        with Session(self._engine) as db, db.begin():
            self._here.forget_gone(db)

    def close(self) -> None:
        """The server stops: interrupt every running trial, then stop the runner's thread."""
        with self._lock:
            running = list(self._live)
        for trial_id in running:
            try:
                self._end(Ending(trial_id, "interrupted", SERVER_STOPPED), patience_s=0.0)
            except TRANSIENT as error:  # the database away: the next start interrupts it
                log.error("trial %d: its end could not be stored at shutdown (%s)", trial_id, error)
        self._endings.put(None)
        self._worker.join()

    # ---- starting ---------------------------------------------------------------

    @contextlib.contextmanager
    def _start_lock(self, participant_token: str) -> Iterator[None]:
        with self._lock:
            lock = self._starts.setdefault(participant_token, threading.Lock())
        with lock:
            yield

    def _refuse_if_elsewhere(self, participant_token: str) -> None:
        """RunsElsewhere when another live instance runs the participant's trial."""
        with Session(self._engine) as db:
            trial = _running_trial_of(db, participant_token)
            if trial is not None and trial.id is not None:
                self._elsewhere(db, trial)

    def _elsewhere(self, db: Session, trial: Trial) -> bool:
        """For a running trial: RunsElsewhere when another instance that may live runs it;
        True when it is an orphan (no instance runs it: interrupt it), False when it is ours."""
        owner = trial.instance
        assert trial.id is not None
        if owner == self._here.name:
            return False
        if owner is not None and self._may_run(db, owner):
            raise RunsElsewhere(trial.id, owner, trial_session_token(owner, self._here.key, trial.id))
        return True

    def _may_run(self, db: Session, owner: str) -> bool:
        """Whether instance ``owner`` may still run its trials: its heartbeat is fresh, or
        this instance cannot judge yet (InstanceRegistry.judges: the database may have been
        away, and every heartbeat is old for that)."""
        return self._here.is_alive(db, owner) or not self._here.judges()

    def _require_room(self) -> None:
        """Refuse a new trial on a full server before its Trial row is made: a run that
        never started is no attempt. (A session taken meanwhile still refuses it: that
        trial is stored interrupted, with why.)"""
        most = self._sessions.settings.max_sessions
        if len(self._sessions) >= most:
            raise SessionError(f"every one of the {most} live sessions is in use")

    def _trial_to_run(self, participant_token: str, key: str) -> TrialRun:
        """The trial to run for step ``key``. A running trial whose session has gone (not
        yet seen by :meth:`watch`), or that no session of this server runs, is
        interrupted first, so that the step runs again as a new attempt. Each look
        settles one state, so three are enough: an end being stored is waited for, a
        trial whose end could not be stored is stored interrupted here, then the next
        attempt runs."""
        for _ in range(STATES_TO_SETTLE):
            with Session(self._engine) as db:
                participant = participant_by_token(db, participant_token)
                trial = start_trial(db, participant, key, identify=system_identity, instance=self._here.name)
                run = TrialRun.of(trial, system_labels(participant.system_order))
                orphan = self._elsewhere(db, trial)
            if orphan:
                why = SERVER_RESTARTED if trial.instance is None else instance_gone(trial.instance)
                self._store(run.trial_id, "interrupted", why, live=None, patience_s=0.0)
                continue
            with self._lock:
                live = self._live.get(run.trial_id)
                lost = run.trial_id in self._opened and live is None
            if live is not None and live.ending:  # its session is closed first: look here first
                live.ended.wait()
            elif live is not None and live.session is not None and live.session.ended:
                self._end(Ending(run.trial_id, "interrupted", session_ended=True), patience_s=0.0)
            elif lost:
                self._store(run.trial_id, "interrupted", NOT_STORED, live=None, patience_s=0.0)
            else:
                return run
        raise RuntimeError(f"trial {run.trial_id} of step {key!r} was still running after its interruption")

    def _open(self, participant_token: str, run: TrialRun) -> LiveSession:
        live = LiveTrial(run.trial_id, participant_token)
        with self._lock:
            self._live[run.trial_id] = live
            self._opened.add(run.trial_id)
        try:
            session = self._sessions.create(
                run.task,
                run.system,
                modes=run.modes,
                scene_options=dict(run.scene_options),
                control=dict(run.control),
                trial=run.spec,
                listener=self,
                token=trial_session_token(self._here.name, self._here.key, run.trial_id),
            )
        except Exception as error:
            live.ready.set()
            self._end(Ending(run.trial_id, "interrupted", start_failed(error)), patience_s=0.0)
            raise
        with self._lock:
            live.session = session
            live.opened_s = live.away_since_s = time.monotonic()  # its page has the grace from now to connect
            self._remember(session.token, SessionTrial(run.trial_id, run.label))
        live.ready.set()
        log.info("trial %d (%s) runs in live session %s", run.trial_id, run.step_key, session.token[:8])
        return session

    def _remember(self, session_token: str, known: SessionTrial) -> None:
        self._by_session[session_token] = known
        while len(self._by_session) > ENDED_KEPT + len(self._live):
            self._by_session.popitem(last=False)

    # ---- ending -----------------------------------------------------------------

    def _store_endings(self) -> None:
        while (ending := self._endings.get()) is not None:
            try:
                if ending.foreign:
                    self._store(ending.trial_id, ending.outcome, ending.reason, live=None, patience_s=0.0)
                else:
                    self._end(ending)
            except Exception:
                log.exception("trial %d: its end (%s) could not be stored", ending.trial_id, ending.outcome)
            finally:
                if ending.foreign:
                    with self._lock:
                        self._foreign.discard(ending.trial_id)

    def _claim(self, trial_id: int) -> LiveTrial | None:
        """The live trial, for the one caller that stores its end (None: not running
        here, or its end is being stored already)."""
        with self._lock:
            live = self._live.get(trial_id)
            if live is None or live.ending:
                return None
            live.ending = True
            return live

    def _end(self, ending: Ending, patience_s: float | None = None) -> None:
        """Store a trial's end (waiting at most ``patience_s``, by default
        STORE_PATIENCE_S, for a database that does not answer) and close its session.
        A finished trial's session is closed after its end is stored; an interrupted or
        abandoned one's first, so that no batch arrives after the log is read. A trial
        its session has reported over (success, timeout) ends so, whatever cut it off
        since."""
        live = self._claim(ending.trial_id)
        if live is None:
            return
        live.ready.wait()  # a trial can end before its session is handed over to us
        session = live.session
        reported = None if session is None else session.trial_ended
        outcome = ending.outcome if reported is None else reported.outcome
        reason = None if reported is not None else ending.reason
        if reported is None and ending.session_ended and session is not None:
            reason = session_ended(str(session.ended_error()))  # before we close it, which says why
        try:
            if outcome not in ("success", "timeout"):
                self._close(live, TRIAL_CLOSINGS[outcome])
                if session is not None and session.trial_ended is not None:  # it came while closing
                    outcome, reason = session.trial_ended.outcome, None
            patience = STORE_PATIENCE_S if patience_s is None else patience_s
            self._store(ending.trial_id, outcome, reason, live, patience)
        finally:
            self._close(live, TRIAL_CLOSINGS[outcome])
            with self._lock:
                del self._live[ending.trial_id]
            live.ended.set()

    def _store(
        self, trial_id: int, outcome: str, reason: str | None, live: LiveTrial | None, patience_s: float
    ) -> None:
        """Store the trial's end once the recorder has committed its batches; while the
        database does not answer, wait for it (at most ``patience_s``), so that a short
        outage neither loses the end nor stores it without its metrics."""
        wait_s, deadline = RETRY_FIRST_S, time.monotonic() + patience_s
        while True:
            flushed = self._recorder.flush(FLUSH_TIMEOUT_S, trial_id)
            late = time.monotonic() >= deadline
            if flushed or late:
                try:
                    self._store_once(trial_id, outcome, reason, live, flushed)
                    return
                except TRANSIENT as error:
                    if late:
                        raise
                    log.warning("trial %d: its end is not stored yet (%s); retrying", trial_id, error)
            else:
                log.warning("trial %d: its batches are not all committed yet; its end waits", trial_id)
            time.sleep(wait_s)
            wait_s = min(2 * wait_s, RETRY_MAX_S)

    def _store_once(
        self, trial_id: int, outcome: str, reason: str | None, live: LiveTrial | None, flushed: bool
    ) -> None:
        if not flushed:
            log.error(
                "trial %d: the recorder did not commit its batches in time; its end is stored without"
                " metrics",
                trial_id,
            )
        with Session(self._engine) as db:
            metrics, ticks = stored_metrics(db, trial_id)
            metrics = metrics if flushed else None
            stored = finish_trial(db, trial_id, outcome, metrics, reason=reason, ticks=ticks).outcome
        if live is not None and live.session is not None:
            with self._lock:
                known = self._by_session.get(live.session.token)
                if known is not None:
                    known.outcome = stored
        log.info("trial %d ended: %s (%d ticks stored)", trial_id, stored, ticks)

    def _close(self, live: LiveTrial, reason: str) -> None:
        """Close the trial's session (the first reason given is the one its page is told)
        and drop it from the live sessions, so that it no longer counts against their cap."""
        if live.session is not None:
            with contextlib.suppress(UnknownSessionError):  # dropped already: it had ended
                self._sessions.close(live.session.token, reason)


def _running_trial_of(db: Session, participant_token: str) -> Trial | None:
    return running_trial(db, participant_by_token(db, participant_token))


def stored_metrics(db: Session, trial_id: int) -> tuple[TrialMetrics | None, int]:
    """The trial's metrics from its stored log (with the study's pause threshold, in
    its settings), and the ticks stored. No metrics from an empty log, nor from one
    that is not whole (a batch could not be written: the Recorder logged it)."""
    trial = db.get(Trial, trial_id)
    if trial is None:
        return None, 0  # finish_trial says so
    batches = list(db.exec(select(TickBatch).where(col(TickBatch.trial_id) == trial_id)))
    ticks = sum(batch.n_ticks for batch in batches)
    try:
        records = records_of(batches)
        if not records:
            return None, ticks
        return trial_metrics(records, pause_threshold_s=trial.settings["pause_threshold_s"]), ticks
    except (TickLogError, MetricsError):
        log.exception("trial %d: no metrics from its stored log", trial_id)
        return None, ticks
