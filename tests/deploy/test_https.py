"""The proxy: HTTPS with the run's certificate, HTTP sent to HTTPS, the client's scheme and
address as the app sees them (neither taken from what a client claims), and the header
timeout a slow client meets."""

import ipaddress
import json
import re
import secrets
import socket
import ssl
import time
import urllib.parse

import pytest

from tests.deploy.stack import DOMAIN, HEALTH_PATH, Stack, run

SPOOFED_ADDRESS = "203.0.113.7"
"""What a client claims in X-Forwarded-For (a documentation address, RFC 5737)."""
HEADER_TIMEOUT_S = 10.0
"""deploy/Caddyfile's read_header."""


def test_https_answers_with_the_certificate_of_the_runs_ca(stack: Stack):
    assert stack.request("GET", HEALTH_PATH).status == 200
    with (
        socket.create_connection(("127.0.0.1", stack.https_port), timeout=10) as raw,
        pytest.raises(ssl.SSLCertVerificationError),
    ):
        ssl.create_default_context().wrap_socket(raw, server_hostname=DOMAIN)


def test_http_is_redirected_to_https(stack: Stack):
    answer = stack.request("GET", f"{HEALTH_PATH}?from=http", headers={"Host": DOMAIN}, https=False)
    assert answer.status == 308
    assert answer.headers["Location"] == f"https://{DOMAIN}{HEALTH_PATH}?from=http"


def test_a_login_over_https_gets_a_secure_cookie_and_the_clients_own_address(stack: Stack):
    name, password = "deploy-test", secrets.token_urlsafe(16)
    stack.exec(
        "app", "pointandgo", "admin", "create-user", name, "--password-stdin", input_text=password + "\n"
    )
    claims = {"X-Forwarded-For": SPOOFED_ADDRESS, "X-Forwarded-Proto": "http"}
    form = stack.request("GET", "/admin/login", headers=claims)
    assert form.status == 200
    (token,) = re.findall(rb'name="csrf_token" value="([^"]+)"', form.body)
    cookie = form.headers["Set-Cookie"].split(";")[0]
    body = urllib.parse.urlencode(
        {"csrf_token": token.decode(), "next": "/admin/", "name": name, "password": password}
    )
    logged_in = stack.request(
        "POST",
        "/admin/login",
        body=body.encode(),
        headers={**claims, "Cookie": cookie, "Content-Type": "application/x-www-form-urlencoded"},
    )
    assert logged_in.status == 303, logged_in.body[:500]
    (admin,) = [c for c in logged_in.headers.get_all("Set-Cookie") if c.startswith("pointandgo_admin=")]
    assert "secure" in [attribute.strip().lower() for attribute in admin.split(";")], admin

    ((after,),) = stack.psql("SELECT after FROM audit_entry WHERE action = 'login' ORDER BY id DESC LIMIT 1")
    address = ipaddress.ip_address(json.loads(after)["address"])
    edge = json.loads(run(["docker", "network", "inspect", f"{stack.project}_edge"]).stdout)[0]
    subnets = [ipaddress.ip_network(config["Subnet"]) for config in edge["IPAM"]["Config"]]
    # From loopback the client is Docker's port forwarder on the proxy's network; from the
    # internet it is the client's own address.
    assert any(address in subnet for subnet in subnets), (address, subnets)


def test_a_client_that_sends_its_headers_slowly_is_cut_off(stack: Stack):
    closed_after = _seconds_until_closed_while_sending_a_header_slowly(stack)
    assert HEADER_TIMEOUT_S - 1 < closed_after < HEADER_TIMEOUT_S + 5, closed_after


def _seconds_until_closed_while_sending_a_header_slowly(stack: Stack) -> float:
    """How long the proxy keeps a connection whose request's header never ends (a byte a
    second) open [s]."""
    context = ssl.create_default_context(cafile=str(stack.ca_file))
    with (
        socket.create_connection(("127.0.0.1", stack.https_port), timeout=30) as raw,
        context.wrap_socket(raw, server_hostname=DOMAIN) as slow,
    ):
        opened = time.monotonic()
        slow.sendall(f"GET {HEALTH_PATH} HTTP/1.1\r\nHost: {DOMAIN}\r\n".encode())
        slow.settimeout(1.0)
        while time.monotonic() - opened < HEADER_TIMEOUT_S * 3:
            try:
                slow.sendall(b"X")
                if slow.recv(1024) == b"":
                    return time.monotonic() - opened
            except TimeoutError:
                continue
            except (ConnectionError, ssl.SSLError):
                return time.monotonic() - opened
    raise AssertionError(f"still open after {HEADER_TIMEOUT_S * 3} s")
