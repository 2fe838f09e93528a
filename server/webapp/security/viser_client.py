"""viser's built client page, and its inline scripts as a Content-Security-Policy names
them: the SHA-256 of each.

viser 1.1.1's client is one self-contained page (viser/client/build/index.html): an
inline loader script carries the application packed in its ``data-p`` attribute (in
an 88-character alphabet, 5 characters for 4 bytes, zstd-compressed), with the length
of its stylesheet (``data-ss``) and of its script (``data-cs``). The loader unpacks
them with a WebAssembly zstd decoder and adds the stylesheet as a ``<style>`` and the
script as an inline ``<script type="module">``. A policy that allows these two
scripts by their hashes (and no other script) lets the client run and nothing else:
not a script another server would send it (viser runs such a message with
``Function()``, which the policy refuses), nor one an HTML snippet would carry.

The hashes are computed here from the installed client, so that they follow viser's
version; a page whose layout is not this one is a :class:`ViserClientError` at start,
not a view that silently does not run.
"""

from __future__ import annotations

import base64
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import viser
import zstandard

CLIENT_PAGE = Path(viser.__file__).parent / "client" / "build" / "index.html"
"""viser's built client: one self-contained page that connects to the server its
``?websocket=`` names, else to its own address (server/webapp/routes/viewer.py)."""
CLIENT_HTML = CLIENT_PAGE.read_text()
PACKING_ALPHABET = "!#$%()*+,-./0123456789:;=?@ABCDEFGHIJKLMNOPQRSTUVWXYZ[\\]^_abcdefghijklmnopqrstuvwxyz{|}~"
"""The loader's alphabet (its constant ``A``): each character a digit of base 88. None
needs escaping in an HTML attribute, so the attribute holds the packed text as it is."""
DIGITS_PER_GROUP = 5
BYTES_PER_GROUP = 4
"""88**5 > 2**32: 5 digits carry 4 bytes (big-endian); a last group of r digits, r - 1."""
LOADER = re.compile(r'<script data-p="([^"]*)" data-ss="(\d+)" data-cs="(\d+)">(.*?)</script>', re.S)


class ViserClientError(Exception):
    """viser's client page is not laid out as this module reads it (another viser version)."""


@dataclass(frozen=True)
class ClientScripts:
    """The base64 SHA-256 digests of the page's inline scripts: the loader, and the
    application it adds."""

    loader_sha256: str
    application_sha256: str


def unpack(packed: str) -> bytes:
    """The bytes the loader's ``de`` function makes of ``packed``."""
    value_of = {character: value for value, character in enumerate(PACKING_ALPHABET)}
    base = len(PACKING_ALPHABET)
    out = bytearray()
    for start in range(0, len(packed), DIGITS_PER_GROUP):
        group = packed[start : start + DIGITS_PER_GROUP]
        value = 0
        for character in group:
            value = value * base + value_of[character]
        out += value.to_bytes(BYTES_PER_GROUP if len(group) == DIGITS_PER_GROUP else len(group) - 1, "big")
    return bytes(out)


def sha256_base64(text: str) -> str:
    """The digest a CSP hash source gives for an inline element's text (UTF-8)."""
    return base64.b64encode(hashlib.sha256(text.encode()).digest()).decode()


def client_scripts(page: str) -> ClientScripts:
    """The hashes of the inline scripts viser's client ``page`` runs."""
    found = LOADER.search(page)
    if found is None:
        raise ViserClientError("viser's client page has no packed loader script (<script data-p=…>)")
    packed, style_length, script_length, loader = found.groups()
    size = int(style_length) + int(script_length)
    try:
        unpacked = zstandard.ZstdDecompressor().decompress(unpack(packed), max_output_size=size)
    except (KeyError, zstandard.ZstdError) as error:
        raise ViserClientError(f"viser's client page's packed application cannot be read: {error}") from None
    if len(unpacked) != size:
        raise ViserClientError(f"viser's client page unpacks to {len(unpacked)} bytes, not {size}")
    application = unpacked[int(style_length) :].decode()
    return ClientScripts(loader_sha256=sha256_base64(loader), application_sha256=sha256_base64(application))
