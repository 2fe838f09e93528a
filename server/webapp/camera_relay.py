"""What a view's relay passes on of a browser's camera reports: only well-formed ones,
at most CAMERA_REPORT_HZ per session, the latest of each socket kept
(server/webapp/routes/viewer.py).

viser 1.1.1 trusts its client's ``ViewerCameraMessage``: one with a field missing is a
TypeError in its consumer, which drops the connection; one with a pose that is not
finite fails in its thread pool, a traceback printed for each, queued without bound (a
flood of them slowed the session's own simulation to a twentieth of real time). So the
relay reads each report as :class:`CameraReport` (every field viser needs, of its type
and length, finite, and sane) and drops anything else unread, without a word: a
browser's viser client never sends such a report, and a log line per message would be
the flood's own amplifier.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Awaitable, Callable
from typing import Annotated, Literal

import msgspec

CAMERA_REPORT_HZ = 60.0
"""Camera reports passed on per socket, at most: the client reports once per animation
frame while its camera moves (60 Hz on a usual screen); more adds nothing to see."""
MAX_COORDINATE_M = 1e4
"""A reported point farther than this from the origin along any axis [m] is no view of a
kitchen table (the server's bounds keep the view within metres of it)."""
MIN_LOOK_DISTANCE_M = 1e-3
"""A camera closer than this to the point it looks at [m] looks nowhere (viser refuses
one at it; the server's bounds keep a view at least 0.35 m from it)."""
MAX_IMAGE_PX = 1 << 15
"""A reported canvas side longer than this [px] is no screen."""

Coordinate = Annotated[float, msgspec.Meta(ge=-MAX_COORDINATE_M, le=MAX_COORDINATE_M)]
Unit = Annotated[float, msgspec.Meta(ge=-1.0, le=1.0)]
Side = Annotated[int, msgspec.Meta(ge=1, le=MAX_IMAGE_PX)]
Point = tuple[Coordinate, Coordinate, Coordinate]


class CameraReport(msgspec.Struct, forbid_unknown_fields=True):
    """viser 1.1.1's ``ViewerCameraMessage`` (viser/_messages.py), field for field:
    position, look-at point [m] and up direction in the world frame, orientation
    ``wxyz``, vertical field of view ``fov`` [rad], clipping distances [m], canvas [px]."""

    type: Literal["ViewerCameraMessage"]
    wxyz: tuple[Unit, Unit, Unit, Unit]
    position: Point
    fov: Annotated[float, msgspec.Meta(gt=0.0, lt=math.pi)]
    near: Annotated[float, msgspec.Meta(gt=0.0, le=MAX_COORDINATE_M)]
    far: Annotated[float, msgspec.Meta(gt=0.0, le=MAX_COORDINATE_M)]
    image_height: Side
    image_width: Side
    look_at: Point
    up_direction: tuple[Unit, Unit, Unit]


_decoder = msgspec.msgpack.Decoder(CameraReport)


def camera_report(data: bytes) -> CameraReport | None:
    """``data`` read as a camera report, or None if it is not a well-formed one (msgspec's
    bounds refuse NaN as well: no comparison holds for it)."""
    try:
        report = _decoder.decode(data)
    except (msgspec.DecodeError, msgspec.ValidationError):
        return None
    vectors = (report.wxyz, report.up_direction)
    if report.far <= report.near or any(not any(vector) for vector in vectors):
        return None
    if math.dist(report.position, report.look_at) < MIN_LOOK_DISTANCE_M:
        return None  # viser refuses a camera that looks at its own position, with a traceback
    return report


class ReportPace:
    """The pace camera reports go to one viser server at: at most ``hz`` a second, all its
    sockets' together (each socket a client of the same session's viser server, whose
    work is per report: 100 sockets each at 60 a second slowed its simulation to 0.42 of
    real time)."""

    def __init__(self, hz: float = CAMERA_REPORT_HZ) -> None:
        self._interval_s = 1.0 / hz
        self._next_s = 0.0
        self._turns = asyncio.Lock()

    async def turn(self) -> None:
        """Wait for the next report's turn (one caller at a time, in order)."""
        async with self._turns:
            await asyncio.sleep(max(0.0, self._next_s - time.monotonic()))
            self._next_s = time.monotonic() + self._interval_s


class LatestCamera:
    """A socket's camera reports on their way to viser: at ``pace`` (its own, unless
    shared with the session's other sockets), and of the reports that came too soon only
    the latest, sent once its turn has come (the pose a drag ends at is never dropped)."""

    def __init__(self, pace: ReportPace | None = None) -> None:
        self._pace = pace or ReportPace()
        self._latest: bytes | None = None
        self._waiting = asyncio.Event()

    def put(self, data: bytes) -> None:
        """A well-formed report (raw): replaces any still waiting."""
        self._latest = data
        self._waiting.set()

    async def send(self, send: Callable[[bytes], Awaitable[None]]) -> None:
        """Send the reports put, through ``send``, paced: runs until cancelled."""
        while True:
            await self._waiting.wait()
            await self._pace.turn()
            self._waiting.clear()
            data, self._latest = self._latest, None
            if data is not None:
                await send(data)
