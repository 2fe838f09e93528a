"""What a view's relay passes of a browser's camera reports (server/webapp/camera_relay.py):
only the well-formed ones viser can take, paced per socket, the latest kept."""

import asyncio
import dataclasses
import math

import msgspec
import pytest
from viser import _messages

from server.webapp.camera_relay import CAMERA_REPORT_HZ, CameraReport, LatestCamera, ReportPace, camera_report
from server.webapp.routes.viewer import NOTHING_FORWARDED, view_only_message

REPORT = {
    "type": "ViewerCameraMessage",
    "wxyz": [1.0, 0.0, 0.0, 0.0],
    "position": [-0.32, 0.42, 0.75],
    "fov": 1.0,
    "near": 0.01,
    "far": 100.0,
    "image_height": 600,
    "image_width": 800,
    "look_at": [0.5, 0.0, 0.3],
    "up_direction": [0.0, 0.0, 1.0],
}
"""A report as viser's client sends one (every field of viser's ViewerCameraMessage)."""


def _encoded(**changed):
    return msgspec.msgpack.encode(REPORT | changed)


def test_the_report_has_every_field_viser_reads():
    viser_fields = {field.name for field in dataclasses.fields(_messages.ViewerCameraMessage)}
    assert set(CameraReport.__struct_fields__) - {"type"} == viser_fields
    assert set(REPORT) - {"type"} == viser_fields
    assert view_only_message(_encoded())
    assert not view_only_message(_encoded(), NOTHING_FORWARDED), "the second view's camera stays the server's"


@pytest.mark.parametrize(
    "changed",
    [
        {"position": [math.nan, 0.0, 1.0]},
        {"look_at": [0.0, math.inf, 0.3]},
        {"up_direction": [0.0, 0.0, -math.nan]},
        {"wxyz": [math.nan, 0.0, 0.0, 0.0]},
        {"fov": math.nan},
        {"fov": 0.0},
        {"near": math.inf},
        {"far": 0.001},  # nearer than near
        {"position": [0.0, 1.0]},
        {"position": [0.0, 1.0, 2.0, 3.0]},
        {"position": ["0", "1", "2"]},
        {"position": "0,1,2"},
        {"image_width": 1.5},
        {"image_height": 0},
        {"up_direction": [0.0, 0.0, 0.0]},
        {"position": [1e300, 0.0, 0.0]},
        {"type": "ScenePointerMessage"},
        {"extra": 1},
        {"position": [0.5, 0.2, 0.8], "look_at": [0.5, 0.2, 0.8]},  # viser: look_at cannot equal position
    ],
)
def test_a_report_viser_could_not_take_is_not_passed_on(changed):
    assert camera_report(_encoded(**changed)) is None
    assert not view_only_message(_encoded(**changed))


@pytest.mark.parametrize("missing", [name for name in REPORT if name != "type"] + ["type"])
def test_a_report_with_a_field_missing_is_not_passed_on(missing):
    report = {name: value for name, value in REPORT.items() if name != missing}
    assert not view_only_message(msgspec.msgpack.encode(report))


def test_a_flood_of_reports_is_paced_and_its_last_report_goes():
    async def flood() -> list[bytes]:
        sent: list[bytes] = []

        async def send(data: bytes) -> None:
            sent.append(data)

        latest = LatestCamera()
        pacer = asyncio.create_task(latest.send(send))
        loop = asyncio.get_running_loop()
        began = loop.time()
        index = 0
        while loop.time() - began < 0.5:
            latest.put(_encoded(fov=1.0 + index * 1e-6))
            index += 1
            await asyncio.sleep(0)
        last = _encoded(fov=2.0)
        latest.put(last)
        await asyncio.sleep(2.0 / CAMERA_REPORT_HZ)
        pacer.cancel()
        assert index > 10 * CAMERA_REPORT_HZ * 0.5, "the flood outran the pace"
        return [*sent, last]

    sent = asyncio.run(flood())
    *passed, last = sent
    assert len(passed) <= CAMERA_REPORT_HZ * 0.5 + 3, "at most the pace, over the flood's half second"
    assert passed[-1] == last, "the pose the flood ended at went"


def test_the_sockets_of_one_session_share_one_pace():
    """Three sockets of one session flooding at once pass, together, at most the pace of
    one (each socket's last report still goes): more sockets are not more reports."""

    async def flood() -> tuple[list[bytes], list[bytes]]:
        sent: list[bytes] = []

        async def send(data: bytes) -> None:
            sent.append(data)

        pace = ReportPace()
        sockets = [LatestCamera(pace) for _ in range(3)]
        pacers = [asyncio.create_task(socket.send(send)) for socket in sockets]
        loop = asyncio.get_running_loop()
        began = loop.time()
        index = 0
        while loop.time() - began < 0.5:
            for socket in sockets:
                socket.put(_encoded(fov=1.0 + index * 1e-6))
                index += 1
            await asyncio.sleep(0)
        lasts = [_encoded(fov=2.0 + i * 0.1) for i in range(len(sockets))]
        for socket, last in zip(sockets, lasts, strict=True):
            socket.put(last)
        await asyncio.sleep(5.0 / CAMERA_REPORT_HZ)
        for pacer in pacers:
            pacer.cancel()
        return sent, lasts

    sent, lasts = asyncio.run(flood())
    assert len(sent) <= CAMERA_REPORT_HZ * (0.5 + 5.0 / CAMERA_REPORT_HZ) + 3, "one pace for the three"
    assert set(lasts) <= set(sent), "each socket's last pose went"
