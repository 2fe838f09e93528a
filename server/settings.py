"""The one Settings object: environment variables with a POINTANDGO_ prefix and an optional .env
(which may hold other names too: docker-compose.yml's settings, read by Compose)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Annotated, Literal, Self

from dotenv import dotenv_values
from pydantic import Field, SecretStr, ValidationError, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from server.instances.names import check_name, default_name

PositiveSeconds = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]

PREFIX = "POINTANDGO_"
MIN_SECRET_KEY_LENGTH = 32
"""The shortest secret key production takes [characters]: secrets.token_urlsafe(32)
gives 43 of them, 256 bits."""
PLACEHOLDER_SECRET_KEYS = frozenset({"changethis", "change-me", "changeme", "secret", "secret-key", "dev"})
"""Keys copied from examples; refused outside development whatever their length."""
HOW_TO_SET_THE_KEY = (
    "set POINTANDGO_SECRET_KEY (in the environment or in .env) to a long random value,"
    ' for example the output of: python -c "import secrets; print(secrets.token_urlsafe(32))"'
)


class Settings(BaseSettings):
    """Server configuration. Every field can be set as POINTANDGO_<NAME>."""

    model_config = SettingsConfigDict(env_prefix="POINTANDGO_", env_file=".env", extra="ignore")
    """A name without the prefix is someone else's (Compose's, in .env); one with it that
    names no setting is refused (:meth:`_no_unknown_names`): a typo must not pass unseen."""

    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=1, le=65535)] = 8000
    control_hz: Annotated[float, Field(ge=60.0, le=500.0)] = 100.0
    """Control rate of a live session (the paper's arm: >= 60 Hz); physics runs at 500 Hz."""
    display_hz: Annotated[float, Field(gt=0.0, le=60.0)] = 60.0
    """Most scene frames a viewer is sent per second."""
    input_timeout_s: PositiveSeconds = 0.15
    """No input sample for this long and nobody is at the stick: every system holds the tool.
    The budget: still (pinch below 2 mm/s) within 0.30 s of the last input message,
    of which a release takes up to 0.10 s (docs/control.md); 0.15 s leaves 0.05 s
    for the last message's own way, and is still 9 input periods of a 60 Hz page."""
    session_idle_timeout_s: PositiveSeconds = 60.0
    """A sandbox session that has had no input (nor reset) for this long is closed;
    reading its state does not count. A study trial's session ends by the trial's own
    rules (its time limit, trial_reconnect_grace_s). A replay nobody has asked anything
    of for this long is closed too."""
    max_sessions: Annotated[int, Field(ge=1, le=64)] = 8
    """Live sessions at once, each a process forked from the fork server. One measures
    about 150 MB RSS, but most of it is shared with the fork server and the other
    sessions: each costs about 23 MB of its own (USS) and, with 8 running, about 38 MB
    with its share of what is shared (PSS), beside the web server (118 MB of its own,
    with the study's database stack) and the fork server (18 MB of its own), measured by
    benchmarks/session_memory.py (banana, a viewer and an input client each). On
    2 cores, 8 cereal sessions keep real time and the latency goal, 12 lose display
    frames (README)."""
    max_message_bytes: Annotated[int, Field(ge=256, le=65536)] = 4096
    """Larger websocket messages are refused (UTF-8 bytes, not characters)."""
    max_body_bytes: Annotated[int, Field(ge=1024, le=1_048_576)] = 16_384
    """Larger HTTP request bodies are refused (413); every body this server takes is
    a few hundred bytes."""
    request_header_timeout_s: PositiveSeconds = 10.0
    """A connection whose request line and headers are not all in within this long (of
    its opening, or of its last response) is closed [s]: a browser sends them in one
    packet, and uvicorn itself would wait for ever (server/header_timeout.py)."""
    database_url: str = "sqlite:///data/pointandgo.db"
    """The study database (SQLAlchemy URL): a SQLite file under ./data by default,
    or PostgreSQL through psycopg 3 (postgresql+psycopg://user@host/name)."""
    trial_reconnect_grace_s: PositiveSeconds = 15.0
    """A study trial whose page has been away (no input socket open) this long is
    interrupted, and runs again; a reload within it returns to the same trial. A page
    whose socket is open is there, though it sends no input (its 3D view loading)."""
    trial_view_timeout_s: PositiveSeconds = 300.0
    """A study trial's clock starts when its page's 3D view has drawn (or at its first
    input); a trial whose view has not drawn this long after its start is interrupted,
    nothing measured, and runs again. A full-detail view took a minute to load on a slow
    computer (software WebGL); five times that is a browser that will not draw it."""
    instance: str = Field(default_factory=default_name)
    """This app instance's name, a DNS label (server/instances/names.py): by default the
    host's name, which in a container is its id. Instances that share a database have
    different names and the same secret key; a proxy reaches each by its name
    (docs/deployment.md)."""
    instance_heartbeat_s: Annotated[float, Field(ge=0.1, le=60.0)] = 2.0
    """How often an instance writes its heartbeat, and looks for its trials' end requests and
    for trials left by instances that are gone [s]."""
    instance_expiry_s: Annotated[float, Field(ge=1.0, le=600.0)] = 10.0
    """An instance whose heartbeat is older than this is gone [s]: another interrupts its
    running trials, which run again there. Five heartbeats: a busy instance misses a few."""
    viewer: bool = True
    """Stream each live session's scene through viser (off for headless tools and tests)."""
    max_playbacks: Annotated[int, Field(ge=1, le=16)] = 2
    """Replays at once: each re-simulates on a core until its trial is done, at a lower
    priority than the live sessions."""
    environment: Literal["development", "production"] = "development"
    """production refuses to start without a real secret key (docs/security.md)."""
    sandbox: bool = Field(default_factory=lambda fields: fields.get("environment") == "development")
    """Whether anyone may start a live session (the sandbox page, POST /api/sessions):
    on in development, off in production unless set (then only a study's participants
    start sessions). Defined after ``environment``, which its default is read from."""
    sandbox_share: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.5
    """The fraction of ``max_sessions`` the sandbox may hold at once, rounded down
    (8 -> 4): below 1, so that the last places are always a study's and a participant's
    trial can start however busy the sandbox is."""
    sandbox_sessions_per_address: Annotated[int, Field(ge=1)] = 2
    """Sandbox sessions one client address may hold at once (an IPv6 address by its /64,
    what one subscriber is given): one visitor cannot take every sandbox place."""
    sandbox_session_lifetime_s: PositiveSeconds = 15 * 60.0
    """A sandbox session is closed this long after it opened, whatever it does [s]: long
    enough to try every system on a task, short enough that a page left open (it sends
    input all the time) frees its place."""
    secret_key: SecretStr | None = None
    """Signs the login form's token. In development, none means a random key for each
    server process (a login form opened before a restart must be reloaded)."""
    admin_session_hours: Annotated[float, Field(gt=0.0, le=24.0 * 30)] = 12.0
    """An experimenter's login lasts this long [h] (a lab day), then asks again."""
    login_failures_per_account: Annotated[int, Field(ge=1)] = 5
    """Failed logins taken per account name within the window; then 429 until the
    oldest leaves the window. Five mistypes are plenty; a guesser gets 480 a day."""
    login_failures_per_address: Annotated[int, Field(ge=1)] = 20
    """Failed logins taken per client address within the window, whatever the names
    (a lab behind one address has a few experimenters)."""
    login_failure_window_s: Annotated[int, Field(ge=1)] = 15 * 60
    """The moving window failed logins are counted in [s]."""
    login_failures_per_server: Annotated[int, Field(ge=1)] = 100
    """Failed logins taken from all addresses together within the window; past it, an
    address that has itself failed within the window is refused, one that has not is
    still checked (docs/security.md). A lab's mistypes are a handful; an attack from many
    addresses is then down to one check per address per window."""
    login_checks_at_once: Annotated[int, Field(ge=1, le=8)] = 1
    """Login passwords checked at once, each an argon2id verification of 64 MiB and about
    0.5 s of one core (0.2-0.3 s on an idle 2-core machine): one leaves the other core to
    the live trials, and logins of a lab are seconds apart."""
    login_checks_waiting: Annotated[int, Field(ge=0, le=32)] = 4
    """Logins that may wait for their turn to be checked; more at once are answered 503 at
    once. Each waiting login holds one of the server's 40 worker threads, so a flood of
    logins leaves the other 35 to every other route."""
    login_check_wait_s: Annotated[float, Field(gt=0.0, le=60.0)] = 5.0
    """The longest a login waits for its turn [s], then it is answered 503: four checks
    ahead of it take 2 s at 0.5 s each, 5 s leaves room for a busy machine."""

    @model_validator(mode="after")
    def _no_unknown_names(self) -> Self:
        env_file = self.model_config.get("env_file")
        from_file = dotenv_values(env_file) if isinstance(env_file, str) and Path(env_file).is_file() else {}
        known = {f"{PREFIX}{name.upper()}" for name in type(self).model_fields}
        given = {name.upper() for name in (*os.environ, *from_file) if name.upper().startswith(PREFIX)}
        unknown = sorted(given - known)
        if unknown:
            raise ValueError(f"no such setting: {', '.join(unknown)} (server/settings.py lists them)")
        return self

    @field_validator("instance")
    @classmethod
    def _an_instance_name(cls, name: str) -> str:
        return check_name(name)

    @model_validator(mode="after")
    def _a_heartbeat_within_the_expiry(self) -> Self:
        if self.instance_expiry_s < 3 * self.instance_heartbeat_s:
            raise ValueError(
                "POINTANDGO_INSTANCE_EXPIRY_S must be at least three heartbeats"
                f" (POINTANDGO_INSTANCE_HEARTBEAT_S = {self.instance_heartbeat_s:g} s)"
            )
        return self

    @model_validator(mode="after")
    def _a_real_key_outside_development(self) -> Self:
        if self.environment == "development":
            return self
        key = None if self.secret_key is None else self.secret_key.get_secret_value()
        if key is None or not key.strip():
            raise ValueError(f"production needs a secret key: {HOW_TO_SET_THE_KEY}")
        if key.strip().lower() in PLACEHOLDER_SECRET_KEYS or len(key) < MIN_SECRET_KEY_LENGTH:
            raise ValueError(
                f"the secret key is a placeholder or shorter than {MIN_SECRET_KEY_LENGTH} characters: "
                + HOW_TO_SET_THE_KEY
            )
        return self

    @property
    def control_dt_s(self) -> float:
        return 1.0 / self.control_hz

    @property
    def sandbox_max_sessions(self) -> int:
        """The sandbox's places: ``sandbox_share`` of ``max_sessions``, rounded down."""
        return math.floor(self.sandbox_share * self.max_sessions)

    def sandbox_summary(self) -> str:
        """One line for `serve` to print: whether the sandbox is on, and why."""
        if "sandbox" in self.model_fields_set:
            why = f"POINTANDGO_SANDBOX={str(self.sandbox).lower()}"
        else:
            why = f"the default in {self.environment}; POINTANDGO_SANDBOX=true|false sets it"
        if not self.sandbox:
            return f"sandbox off ({why}): only a study's participants start live sessions"
        return (
            f"sandbox on ({why}): anyone may start a live session, {self.sandbox_max_sessions} of"
            f" {self.max_sessions} at once, {self.sandbox_sessions_per_address} per address"
        )


class SettingsError(ValueError):
    """Settings that cannot be used, said in one line per problem."""


def load_settings() -> Settings:
    """The settings of the environment and .env, or :class:`SettingsError` saying in
    words what is wrong (for a command to print instead of a traceback)."""
    try:
        return Settings()
    except ValidationError as error:
        problems = []
        for problem in error.errors():
            field = ".".join(str(part) for part in problem["loc"])
            message = problem["msg"].removeprefix("Value error, ")
            problems.append(f"POINTANDGO_{field.upper()}: {message}" if field else message)
        raise SettingsError("; ".join(problems)) from None
