"""The 3D view as a browser receives it, read by a simulated participant: the poses of
the scene's bodies, decoded from the viser messages the view's socket sends.

viser 1.1.1 sends each window of messages as one binary websocket message: the
decompressed and compressed sizes of a msgpack payload (8 bytes each, little-endian),
the zstd-compressed payload, then any numpy arrays as raw buffers, each 8-byte
aligned, that the payload names by ``{"__binary_index": i, "dtype": ...}``. The scene
is built from named nodes (server/live/viewer.py): ``/bodies/PATH`` for each body
that moves on its own, its path down the moving bodies above it
(``/bodies/shoulder_link/half_arm_1_link``) and its pose in the frame of the last of
them (the world's at the top), ``/batches/NAME`` for look-alike bodies sent together (their
poses as arrays), ``/static/NAME`` for what never moves. Node positions and
orientations arrive as ``SetPositionMessage`` and ``SetOrientationMessage``; a
batch's as a ``SceneNodeUpdateMessage`` of its props, or in the message that creates
it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np
import zstandard

SUBPROTOCOL = "viser-v1.1.1"
"""The subprotocol a viser 1.1.1 client asks for (the relay passes it on)."""
HEADER_BYTES = 16
MAX_PAYLOAD_BYTES = 64 << 20
"""A decompressed payload larger than this is refused (a view of a kitchen table sends
kilobytes a frame, and its meshes once)."""
ALIGN = 8


class ViewFormatError(ValueError):
    """A message from the view that is not viser 1.1.1's wire format."""


@dataclass
class View:
    """What the view has shown so far: each named node's latest pose, and counts."""

    positions: dict[str, np.ndarray] = field(default_factory=dict)
    """Node name -> (3,) position [m], or (n, 3) for a batch."""
    wxyzs: dict[str, np.ndarray] = field(default_factory=dict)
    """Node name -> (4,) orientation wxyz, or (n, 4) for a batch."""
    created: set[str] = field(default_factory=set)
    """The nodes made so far, by name: a node at its default pose (at the origin, not
    turned) is sent no pose."""
    frames: int = 0
    """Messages received."""
    received_bytes: int = 0
    updated_at: float = 0.0
    """When the last message that moved something arrived [s, monotonic]."""

    def seen(self) -> View:
        """A copy of what has been shown so far (its poses and the nodes made), as one
        look at the view keeps it."""
        return View(
            positions={name: pose.copy() for name, pose in self.positions.items()},
            wxyzs={name: pose.copy() for name, pose in self.wxyzs.items()},
            created=set(self.created),
        )

    def take(self, raw: bytes) -> None:
        """Read one websocket message (ViewFormatError if it is not viser's)."""
        moved = False
        for message in decode(raw):
            kind, name = message.get("type"), message.get("name")
            if not isinstance(name, str):
                continue
            if kind == "SetPositionMessage":
                self.positions[name] = np.asarray(message["position"], dtype=float)
                moved = True
            elif kind == "SetOrientationMessage":
                self.wxyzs[name] = np.asarray(message["wxyz"], dtype=float)
                moved = True
            elif kind == "SceneNodeUpdateMessage":
                moved |= self._batch(name, message.get("updates") or {})
            elif "props" in message:  # a node's creation carries a batch's first poses
                self.created.add(name)
                moved |= self._batch(name, message.get("props") or {})
        self.frames += 1
        self.received_bytes += len(raw)
        if moved:
            self.updated_at = time.monotonic()

    def _batch(self, name: str, props: dict[str, Any]) -> bool:
        moved = False
        if isinstance(props.get("batched_positions"), np.ndarray):
            self.positions[name] = props["batched_positions"].reshape(-1, 3).astype(float)
            moved = True
        if isinstance(props.get("batched_wxyzs"), np.ndarray):
            self.wxyzs[name] = props["batched_wxyzs"].reshape(-1, 4).astype(float)
            moved = True
        return moved


def decode(raw: bytes) -> list[dict[str, Any]]:
    """The messages of one websocket message, arrays as numpy arrays."""
    if len(raw) < HEADER_BYTES:
        raise ViewFormatError(f"a view message of {len(raw)} bytes is shorter than its header")
    size = int.from_bytes(raw[:8], "little")
    compressed = int.from_bytes(raw[8:16], "little")
    if size > MAX_PAYLOAD_BYTES or HEADER_BYTES + compressed > len(raw):
        raise ViewFormatError("a view message's sizes do not fit it")
    try:
        inner = zstandard.ZstdDecompressor().decompress(
            raw[HEADER_BYTES : HEADER_BYTES + compressed], max_output_size=size
        )
        payload = msgspec.msgpack.decode(inner)
    except (zstandard.ZstdError, msgspec.DecodeError) as error:
        raise ViewFormatError(f"a view message does not decode: {error}") from None
    if not isinstance(payload, dict) or not isinstance(payload.get("messages"), list):
        raise ViewFormatError("a view message holds no list of messages")
    buffers = _buffers(raw, HEADER_BYTES + compressed, payload.get("binaryBufferLengths") or [])
    return [_arrays(message, buffers) for message in payload["messages"] if isinstance(message, dict)]


def _buffers(raw: bytes, start: int, lengths: list[int]) -> list[memoryview]:
    view, offset, buffers = memoryview(raw), start, []
    for length in lengths:
        offset += -offset % ALIGN
        if offset + length > len(raw):
            raise ViewFormatError("a view message's arrays do not fit it")
        buffers.append(view[offset : offset + length])
        offset += length
    return buffers


def _arrays(value: Any, buffers: list[memoryview]) -> Any:
    """``value`` with each binary placeholder replaced by its numpy array."""
    if isinstance(value, dict):
        index = value.get("__binary_index")
        if isinstance(index, int) and 0 <= index < len(buffers):
            return np.frombuffer(buffers[index], dtype=np.dtype(value.get("dtype", "<f4"))).copy()
        return {key: _arrays(item, buffers) for key, item in value.items()}
    if isinstance(value, list):
        return [_arrays(item, buffers) for item in value]
    return value
