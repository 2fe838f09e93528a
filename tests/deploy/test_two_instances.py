"""Two app instances behind the proxy on one database (`--scale app=2`), each request
routed as deploy/Caddyfile says: a key's owner by the name that begins it, a participant
by their token to one instance, anything else to either; an instance stopped leaves its
participants to the other. Each instance is told apart by its access log (uvicorn's line
per request) and by /healthz's instance."""

import collections
import json
import re
import secrets
from collections.abc import Iterator

import pytest

from tests.deploy.stack import Stack, run

REQUESTS = 40
"""Requests of each kind: with two instances, each is missed by chance with p = 2^-39."""
TOKENS = 24
"""Participants' tokens spread over two instances: all on one by chance with p = 2^-23."""


@pytest.fixture(scope="module")
def instances(stack: Stack) -> Iterator[dict[str, str]]:
    """The two app containers' instance names (their host names), each to its container."""
    stack.up(apps=2)
    try:
        containers = stack.containers("app")
        yield {stack.inspect(c)["Config"]["Hostname"]: c for c in containers}
    finally:
        stack.up(apps=1)


def _hits(stack: Stack, instances: dict[str, str], pattern: str) -> dict[str, list[str]]:
    """Per instance, the request paths of its access log that match ``pattern``."""
    return {name: re.findall(rf'"\w+ ({pattern})\S* HTTP', stack.logs(c)) for name, c in instances.items()}


def test_both_instances_are_healthy_and_serve_by_their_names(stack: Stack, instances: dict[str, str]):
    assert len(instances) == 2
    answered = collections.Counter()
    for _ in range(REQUESTS):
        answer = stack.request("GET", "/healthz")
        assert answer.status == 200
        answered[json.loads(answer.body)["instance"]] += 1
    assert set(answered) == set(instances), answered


OWNED_PREFIXES = (
    "/viewer",
    "/live",
    "/ws/sessions",
    "/api/sessions",
    "/admin/playbacks",
    "/api/admin/playbacks",
    "/admin/spectate",
    "/api/admin/spectate",
)
"""The paths whose key names its owner (deploy/Caddyfile's @owned)."""


def test_a_path_with_an_owners_name_goes_to_that_instance(stack: Stack, instances: dict[str, str]):
    tag = secrets.token_hex(4)
    for name in instances:
        for prefix in OWNED_PREFIXES:
            stack.request("GET", f"{prefix}/{name}.{tag}/")
    hits = _hits(stack, instances, rf"/\S+?/[a-z0-9-]+\.{tag}")
    for name in instances:
        assert len(hits[name]) == len(OWNED_PREFIXES), hits
        assert all(f"/{name}.{tag}" in path for path in hits[name]), hits


@pytest.mark.parametrize("name", ["db", "proxy", "app", "localhost", "0", "example"])
def test_a_key_that_names_no_instance_never_sends_the_proxy_elsewhere(stack: Stack, instances, name):
    """Only a container's short id is an owner: another name in the path (the database, a
    host of the network) is not connected to; the request goes to an instance, which
    knows no such session."""
    tag = secrets.token_hex(4)
    answer = stack.request("GET", f"/api/sessions/{name}.{tag}/state")
    assert answer.status == 404, (answer.status, answer.body[:200])
    assert (
        len([p for paths in _hits(stack, instances, rf"/api/sessions/{name}\.{tag}").values() for p in paths])
        == 1
    )


def test_a_participants_requests_stay_on_one_instance(stack: Stack, instances: dict[str, str]):
    tag = secrets.token_hex(4)
    for number in range(TOKENS):
        for _ in range(2):
            stack.request("GET", f"/p/{tag}{number}")
            stack.request("GET", f"/api/p/{tag}{number}/trial")
    hits = _hits(stack, instances, rf"/(?:api/)?p/{tag}\d+")
    where = collections.defaultdict(set)
    for name, paths in hits.items():
        for path in paths:
            where[re.search(rf"{tag}\d+", path).group()].add(name)
    assert len(where) == TOKENS, where
    assert all(len(names) == 1 for names in where.values()), where
    assert {name for names in where.values() for name in names} == set(instances)


def test_other_requests_reach_both_instances(stack: Stack, instances: dict[str, str]):
    tag = secrets.token_hex(4)
    for number in range(REQUESTS):
        stack.request("GET", f"/joystick?{tag}={number}")
    hits = _hits(stack, instances, rf"/joystick\?{tag}")
    assert all(hits.values()), hits


def test_a_stopped_instances_participants_go_to_the_other(stack: Stack, instances: dict[str, str]):
    (stopped, stopped_container), (kept, _) = instances.items()
    tag = secrets.token_hex(4)
    for number in range(TOKENS):
        stack.request("GET", f"/api/p/{tag}{number}")
    moved = sorted(re.findall(rf"{tag}\d+", " ".join(_hits(stack, instances, rf"/api/p/{tag}\d+")[stopped])))
    assert moved
    run(["docker", "stop", "--time", "10", stopped_container])
    for token in moved:
        assert stack.request("GET", f"/api/p/{token}?after-stop").status == 404  # the app's, not a 502
    after = _hits(stack, {kept: instances[kept]}, rf"/api/p/{tag}\d+\?after-stop")[kept]
    assert len(after) == len(moved)


def test_every_login_goes_to_one_instance(stack: Stack, instances: dict[str, str]):
    """So that failed logins are counted, and passwords checked in turn, as on one server."""
    tag = secrets.token_hex(4)
    for number in range(REQUESTS // 2):
        assert stack.request("GET", f"/admin/login?{tag}={number}").status == 200
    hits = _hits(stack, instances, rf"/admin/login\?{tag}")
    assert sorted(len(paths) for paths in hits.values()) == [0, REQUESTS // 2], hits


def test_the_sandbox_is_off(stack: Stack, instances: dict[str, str]):
    """Production's default: only a study's participants start live sessions."""
    body = json.dumps({"scene": "banana", "system": "png"}).encode()
    started = stack.request("POST", "/api/sessions", headers={"content-type": "application/json"}, body=body)
    assert started.status == 403
    assert stack.request("GET", "/").status == 404
