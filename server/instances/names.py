"""Instance names, and the keys that carry their owner's name.

A name is a DNS label (lower-case letters, digits and inner hyphens, at most 63), so
that a proxy can reach the instance by it: in Docker Compose, a container's host name
(its short id) resolves on the project's network. A routed key is ``<owner>.<key>``: a
live session's or a replay's token, or what a spectator watches (``<owner>.<participant
id>``); the proxy reads the owner from the path (deploy/Caddyfile).
"""

from __future__ import annotations

import re
import socket

NAME = re.compile(r"[a-z0-9](?:[a-z0-9-]{0,61}[a-z0-9])?")
SEPARATOR = "."
"""Between the owner's name and the key: never in a name, nor in a token_urlsafe secret."""
FALLBACK_NAME = "local"
"""The name of an instance whose host name is not a DNS label."""


def check_name(name: str) -> str:
    """``name`` if it is a valid instance name, else ValueError saying what one is."""
    if NAME.fullmatch(name) is None:
        raise ValueError(
            f"{name!r} is not an instance name: 1 to 63 lower-case letters, digits and hyphens"
            " (not first or last), a DNS label the proxy can reach the instance by"
        )
    return name


def default_name() -> str:
    """The host's name (its first label, lower-cased) when it is a valid name, else "local"."""
    label = socket.gethostname().split(".")[0].lower()
    return label if NAME.fullmatch(label) else FALLBACK_NAME


def routed(owner: str, key: str) -> str:
    """The key as the owner ``owner`` hands it out: ``<owner>.<key>``."""
    return f"{owner}{SEPARATOR}{key}"


def split(routed_key: str) -> tuple[str, str] | None:
    """(owner, key) of a routed key; None when it carries no valid owner."""
    owner, separator, key = routed_key.partition(SEPARATOR)
    if not separator or not key or NAME.fullmatch(owner) is None:
        return None
    return owner, key
