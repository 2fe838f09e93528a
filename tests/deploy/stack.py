"""The deployment under test: docker-compose.yml's stack, run by Compose as an operator
would, with the images dev.py test-deploy built, a certificate of a CA made for the run,
and ports on loopback that were free. Every command has a time-out."""

from __future__ import annotations

import http.client
import json
import os
import secrets
import socket
import ssl
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = "localhost"
"""The study's name in the test: it resolves to loopback with no change to the machine."""
DB_USER = DB_NAME = "pointandgo"
"""docker-compose.yml's database account and database."""
HEALTH_PATH = "/healthz"
"""What the image's health check asks (Dockerfile): the app serves and its database answers."""
COMMAND_TIMEOUT_S = 180.0
"""The longest one Compose or Docker command may take (an `up` waits for the database's
and the migrations' checks)."""
HEALTHY_WITHIN_S = 120.0
"""Every container of a service is healthy this long after `up` at most: the app's health
check starts answering once its server has migrated and started (20-30 s here)."""

IMAGES = {
    "APP_IMAGE": os.environ.get("DEPLOY_APP_IMAGE", "pointandgo-test-app"),
    "POSTGRES_IMAGE": os.environ.get("DEPLOY_DB_IMAGE", "pointandgo-test-db"),
    "PROXY_IMAGE": os.environ.get("DEPLOY_PROXY_IMAGE", "pointandgo-test-proxy"),
}
"""The images the stack runs (dev.py test-deploy names them in these variables)."""


def compose_program() -> list[str]:
    """`docker compose` (v2) where the Docker client has it, else Debian's docker-compose
    (1.29); DEPLOY_COMPOSE chooses one ("docker compose" or "docker-compose")."""
    chosen = os.environ.get("DEPLOY_COMPOSE")
    if chosen:
        return chosen.split()
    version = subprocess.run(["docker", "compose", "version"], capture_output=True, check=False, timeout=30)
    return ["docker", "compose"] if version.returncode == 0 else ["docker-compose"]


def run(
    command: list[str],
    *,
    timeout_s: float = COMMAND_TIMEOUT_S,
    input_text: str | None = None,
    check: bool = True,
) -> subprocess.CompletedProcess[str]:
    """A command's output; a failure raises with its standard error."""
    done = subprocess.run(
        command, capture_output=True, text=True, input=input_text, timeout=timeout_s, check=False
    )
    if check and done.returncode != 0:
        raise AssertionError(f"{' '.join(command)} exited {done.returncode}:\n{done.stderr[-3000:]}")
    return done


def free_port() -> int:
    """A TCP port of loopback that nothing listens on now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def make_certificates(folder: Path) -> Path:
    """A CA of this run and a certificate it signed for DOMAIN and 127.0.0.1 (openssl):
    cert.pem and key.pem for the proxy (TLS_MODE=files); returns the CA's file."""
    folder.mkdir(parents=True, exist_ok=True)
    ca_key, ca, csr, key = folder / "ca.key", folder / "ca.pem", folder / "leaf.csr", folder / "key.pem"
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes"]
    run(
        [
            "openssl",
            "req",
            "-x509",
            *ec,
            "-keyout",
            str(ca_key),
            "-out",
            str(ca),
            "-days",
            "2",
            "-subj",
            "/CN=pointandgo deployment test CA",
            "-addext",
            "basicConstraints=critical,CA:TRUE",
            "-addext",
            "keyUsage=critical,keyCertSign",
        ]
    )
    run(["openssl", "req", *ec, "-keyout", str(key), "-out", str(csr), "-subj", f"/CN={DOMAIN}"])
    extensions = folder / "leaf.ext"
    extensions.write_text(f"subjectAltName=DNS:{DOMAIN},IP:127.0.0.1\nextendedKeyUsage=serverAuth\n")
    run(
        [
            "openssl",
            "x509",
            "-req",
            "-in",
            str(csr),
            "-CA",
            str(ca),
            "-CAkey",
            str(ca_key),
            "-CAcreateserial",
            "-out",
            str(folder / "cert.pem"),
            "-days",
            "2",
            "-extfile",
            str(extensions),
        ]
    )
    key.chmod(0o644)  # read by the proxy's process in its container
    return ca


@dataclass
class Answer:
    status: int
    headers: http.client.HTTPMessage
    body: bytes


@dataclass
class Stack:
    """One Compose project of docker-compose.yml."""

    project: str
    env_file: Path
    ca_file: Path
    https_port: int
    http_port: int

    @classmethod
    def make(cls, folder: Path) -> Stack:
        ca_file = make_certificates(folder / "certs")
        https_port, http_port = free_port(), free_port()
        settings = {
            "STUDY_DOMAIN": DOMAIN,
            "TLS_MODE": "files",
            "TLS_CERT_DIR": str(folder / "certs"),
            "POINTANDGO_SECRET_KEY": secrets.token_urlsafe(32),
            "POSTGRES_PASSWORD": secrets.token_hex(24),
            "HTTPS_PORT": f"127.0.0.1:{https_port}",
            "HTTP_PORT": f"127.0.0.1:{http_port}",
            **IMAGES,
        }
        env_file = folder / "deploy.env"
        settings["APP_ENV_FILE"] = str(env_file)  # the app's env_file too, as .env is
        env_file.write_text("".join(f"{name}={value}\n" for name, value in settings.items()))
        project = f"pointandgo-deploy-test-{os.getpid()}"
        return cls(project, env_file, ca_file, https_port, http_port)

    @property
    def base_url(self) -> str:
        return f"https://{DOMAIN}:{self.https_port}"

    def compose(
        self,
        *arguments: str,
        timeout_s: float = COMMAND_TIMEOUT_S,
        input_text: str | None = None,
        check: bool = True,
    ) -> subprocess.CompletedProcess[str]:
        files = ["-f", str(ROOT / "docker-compose.yml"), "--env-file", str(self.env_file), "-p", self.project]
        return run(
            [*compose_program(), *files, *arguments], timeout_s=timeout_s, input_text=input_text, check=check
        )

    def up(self, apps: int = 1) -> None:
        """Start (or change) the stack with ``apps`` app instances; return once every
        container is healthy."""
        self.compose("up", "-d", "--scale", f"app={apps}")
        self.wait_healthy()

    def down(self, *, volumes: bool = False) -> None:
        self.compose("down", "--remove-orphans", *(["--volumes"] if volumes else []))

    def containers(self, service: str, *, stopped: bool = False) -> list[str]:
        """The ids of the service's containers (not those of `compose run`), by Compose's labels."""
        labels = [
            f"label=com.docker.compose.project={self.project}",
            f"label=com.docker.compose.service={service}",
            "label=com.docker.compose.oneoff=False",
        ]
        listed = run(
            [
                "docker",
                "ps",
                "--no-trunc",
                "--format",
                "{{.ID}}",
                *(["-a"] if stopped else []),
                *(part for label in labels for part in ("--filter", label)),
            ]
        )
        return listed.stdout.split()

    def inspect(self, container: str) -> dict:
        return json.loads(run(["docker", "inspect", container]).stdout)[0]

    def wait_healthy(self, timeout_s: float = HEALTHY_WITHIN_S) -> None:
        """Until db and app report healthy and the proxy runs; fails with each state."""
        deadline = time.monotonic() + timeout_s
        while True:
            states = {
                service: [self._state(container) for container in self.containers(service, stopped=True)]
                for service in ("db", "app", "proxy")
            }
            if all(states.values()) and all(s in ("healthy", "running") for v in states.values() for s in v):
                return
            restarted = [c for c in self.containers("app", stopped=True) if self.inspect(c)["RestartCount"]]
            if restarted:  # it exited: it will not be healthy by waiting
                raise AssertionError(f"an app instance restarted: {self.logs(restarted[0])[-3000:]}")
            if time.monotonic() > deadline:
                raise AssertionError(f"not all healthy within {timeout_s} s: {states}")
            time.sleep(1.0)

    def _state(self, container: str) -> str:
        state = self.inspect(container)["State"]
        return state["Health"]["Status"] if "Health" in state else state["Status"]

    def exec(
        self,
        service: str,
        *command: str,
        input_text: str | None = None,
        environment: dict[str, str] | None = None,
        timeout_s: float = COMMAND_TIMEOUT_S,
    ) -> str:
        """A command's standard output in the service's (first) container."""
        variables = [
            part for name, value in (environment or {}).items() for part in ("-e", f"{name}={value}")
        ]
        done = self.compose(
            "exec", "-T", *variables, service, *command, input_text=input_text, timeout_s=timeout_s
        )
        return done.stdout

    def psql(self, query: str, database: str = DB_NAME) -> list[list[str]]:
        """The rows of a query in the containerised database, each a list of its fields."""
        out = self.exec(
            "db",
            "psql",
            "-U",
            DB_USER,
            "-d",
            database,
            "-v",
            "ON_ERROR_STOP=1",
            "-At",
            "-F",
            "\t",
            "-c",
            query,
        )
        return [line.split("\t") for line in out.splitlines()]

    def logs(self, container: str) -> str:
        """A container's log, both of its streams."""
        done = run(["docker", "logs", container])
        return done.stdout + done.stderr

    def request(
        self,
        method: str,
        path: str,
        *,
        headers: dict[str, str] | None = None,
        body: bytes | None = None,
        https: bool = True,
    ) -> Answer:
        """One request to the proxy on its published port, as a browser would send it to
        DOMAIN (over HTTPS trusting only the run's CA); redirects are not followed."""
        if https:
            context = ssl.create_default_context(cafile=str(self.ca_file))
            connection: http.client.HTTPConnection = http.client.HTTPSConnection(
                DOMAIN, self.https_port, context=context, timeout=30
            )
        else:
            connection = http.client.HTTPConnection(DOMAIN, self.http_port, timeout=30)
        try:
            connection.request(method, path, body=body, headers=headers or {})
            answer = connection.getresponse()
            return Answer(answer.status, answer.headers, answer.read())
        finally:
            connection.close()

    def save_logs(self, folder: Path) -> None:
        """Each container's log into ``folder``, for a failed run to be read after."""
        folder.mkdir(parents=True, exist_ok=True)
        for service in ("db", "migrate", "app", "proxy"):
            for number, container in enumerate(self.containers(service, stopped=True), start=1):
                (folder / f"{service}-{number}.log").write_text(self.logs(container))
