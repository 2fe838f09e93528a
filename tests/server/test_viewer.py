"""The viser view: nodes made once, only moving bodies sent, relayed through the one public port."""

import contextlib
import time

import msgspec
import mujoco
import numpy as np
import pytest
import zstandard
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from controllers import JoystickSample, make_system
from scenes import make_scene
from server.live.cameras import ABOVE, seat
from server.live.cue_nodes import JAW_COLORS, MOVED_M
from server.live.scene_meshes import body_meshes
from server.live.viewer import SceneViewer, frame_of
from server.settings import Settings
from server.webapp.app import create_app
from server.webapp.routes.viewer import (
    CLOSE_TOO_MANY_VIEWS,
    MAX_VIEWS_PER_SESSION,
    PANEL_HIDDEN,
    TOO_MANY_VIEWS,
    open_views,
)
from tests.server.test_camera_relay import REPORT
from tests.waiting import until


def test_every_visible_body_has_a_mesh_and_alike_bodies_share_a_key():
    scene = make_scene("cereal")
    meshes = body_meshes(scene.model)
    particles = [
        m
        for m in meshes
        if scene.model.body(m.body).name.startswith("cereal_") and m.body != scene.model.body("cereal_box").id
    ]
    assert len(particles) == 40
    assert len({m.key for m in particles}) == 1
    assert all(len(m.mesh.faces) > 0 for m in meshes)


@pytest.fixture
def viewer():
    scene = make_scene("banana")
    view = SceneViewer(scene.model, scene.data, display_hz=60)
    yield scene, view
    view.close()


def test_only_what_moved_is_sent_and_a_turned_joint_sends_one_turn(viewer):
    """Each arm link is sent in its parent's frame: a hinge turned turns its own link's
    node and moves nothing else, and every pose sent is the world's put back together."""
    scene, view = viewer
    positions, wxyzs = view._sent_positions.copy(), view._sent_wxyzs.copy()
    view.offer(frame_of(scene.data, (), view.cue_finder), time.monotonic())
    time.sleep(0.1)
    assert view.frames_sent == 1
    np.testing.assert_array_equal(view._sent_positions, positions)  # nothing moved
    np.testing.assert_array_equal(view._sent_wxyzs, wxyzs)
    for joint in (0, 3):  # joint 1 turns all of the arm, joint 4 the forearm on
        scene.data.qpos[scene.robot.arm_qpos[joint]] += 0.1
        mujoco.mj_kinematics(scene.model, scene.data)
        view.offer(frame_of(scene.data, (), view.cue_finder), time.monotonic())
        time.sleep(0.1)
        (turned_joint,) = np.flatnonzero(scene.model.jnt_qposadr == scene.robot.arm_qpos[joint])
        link = scene.model.jnt_bodyid[turned_joint]
        turned = np.flatnonzero(np.abs(view._sent_wxyzs - wxyzs).max(axis=1) > 1e-9)
        assert list(turned) == [link], "the turned joint's link, and nothing else"
        np.testing.assert_array_equal(view._sent_positions, positions)  # each hinge at its link's origin
        wxyzs = view._sent_wxyzs.copy()
    _assert_the_nodes_put_together_are_the_world(scene, view)


def _assert_the_nodes_put_together_are_the_world(scene, view):
    """Each node's pose composed down its path (its parent's node, that one's, ...) is its
    body's world pose (MuJoCo's xpos, xquat)."""
    by_name = {name: body for body, name in view._tree.names.items()}
    for body, name in view._tree.names.items():
        position, wxyz = view._sent_positions[body].copy(), view._sent_wxyzs[body].copy()
        parent = by_name.get(name.rsplit("/", 1)[0])
        while parent is not None:
            outer_position, outer_wxyz = view._sent_positions[parent], view._sent_wxyzs[parent]
            mujoco.mju_mulPose(position, wxyz, outer_position, outer_wxyz, position.copy(), wxyz.copy())
            parent = by_name.get(view._tree.names[parent].rsplit("/", 1)[0])
        np.testing.assert_allclose(position, scene.data.xpos[body], atol=1e-9)
        np.testing.assert_allclose(wxyz, scene.data.xquat[body], atol=1e-9)


def test_the_page_and_the_relay_serve_the_sessions_view():
    with TestClient(create_app(Settings(max_sessions=2))) as client:
        session = client.post("/api/sessions", json={"scene": "rotation", "system": "png"}).json()
        page = client.get(f"/viewer/{session['token']}/")
        assert page.status_code == 200
        assert "<html" in page.text.lower()
        with client.websocket_connect(f"/viewer/{session['token']}", subprotocols=["viser-v1.1.1"]) as socket:
            first = socket.receive_bytes()  # viser's scene messages, from the session's own server
            assert len(first) > 0


def test_a_session_sends_frames_only_while_a_view_of_it_is_open():
    """Nobody sees a frame that no view is open for: the session makes none, and sends the
    scene again once one opens, its second view's (whose relay passes nothing on, so
    viser would not count it) as well as the main view's."""
    with TestClient(create_app(Settings(max_sessions=2))) as client:
        token = client.post("/api/sessions", json={"scene": "banana", "system": "png"}).json()["token"]
        live = client.app.state.sessions.get(token)

        def frames_while_driven(seconds: float) -> int:
            """Frames sent while the stick is pushed for ``seconds`` [s] (the arm moves)."""
            before = client.get(state_url).json()["frames_sent"]
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                live.put_input(JoystickSample(y=0.5), time.monotonic())
                time.sleep(0.02)
            time.sleep(0.3)  # the state the process sends lags by a tenth of a second
            return client.get(state_url).json()["frames_sent"] - before

        state_url = f"/api/sessions/{token}/state"
        until(lambda: client.get(state_url).json()["frames_sent"] == 1)  # the start, as the loop starts
        assert frames_while_driven(1.0) == 0, "no view open: the arm moves, unseen"
        for path in (f"/viewer/{token}", f"/viewer/{token}/inset"):
            with client.websocket_connect(path, subprotocols=["viser-v1.1.1"]) as socket:
                socket.receive_bytes()  # the scene as last sent
                assert frames_while_driven(1.0) > 10, f"a frame for each display period with {path} open"
                assert socket.receive_bytes(), "and the view is sent them"
            until(lambda: open_views(token) == 0)
            time.sleep(0.3)  # the count has reached the session
            assert frames_while_driven(1.0) == 0, f"{path} closed: none any more"


def test_an_input_from_before_the_view_opened_is_not_timed_as_its_latency(viewer):
    """Input-to-view latency is timed from an input change to the first frame that shows
    it; a change made while no view was open waited for the view, not for a frame."""
    scene, view = viewer
    before = time.monotonic()
    time.sleep(0.05)
    view.watchers = 1  # a view opens
    scene.data.qpos[scene.robot.arm_qpos[0]] += 0.1
    mujoco.mj_kinematics(scene.model, scene.data)
    view.offer(frame_of(scene.data, (), view.cue_finder, before), time.monotonic())
    until(lambda: view.frames_sent == 1)
    assert list(view.latencies_s) == [], "the change came before the view"
    changed = time.monotonic()
    scene.data.qpos[scene.robot.arm_qpos[0]] += 0.1
    mujoco.mj_kinematics(scene.model, scene.data)
    view.offer(frame_of(scene.data, (), view.cue_finder, changed), time.monotonic())
    until(lambda: view.frames_sent == 2)
    (latency,) = view.latencies_s
    assert 0.0 <= latency < time.monotonic() - before - 0.05, "timed from the change after it opened"


def test_the_second_view_is_at_the_servers_camera_and_viser_s_panel_is_hidden():
    with TestClient(create_app(Settings(max_sessions=2)), follow_redirects=False) as client:
        token = client.post("/api/sessions", json={"scene": "rotation", "system": "png"}).json()["token"]
        for asked in (f"/viewer/{token}/inset/", f"/viewer/{token}/inset/?initialCameraPosition=9,9,9"):
            moved = client.get(asked)
            assert moved.status_code == 307, "another camera than the server's is not served"
            assert moved.headers["location"] == f"/viewer/{token}/inset/?{ABOVE.client_query()}"
        inset = client.get(moved.headers["location"])
        assert inset.status_code == 200
        for page in (inset, client.get(f"/viewer/{token}/")):
            assert PANEL_HIDDEN in page.text, "only the canvas is seen"
        with client.websocket_connect(f"/viewer/{token}/inset", subprotocols=["viser-v1.1.1"]) as socket:
            assert len(socket.receive_bytes()) > 0, "the second view sees the same scene"
    # its relay passes no camera: tests/server/test_camera_relay.py


def test_overlays_follow_the_control_system(viewer):
    scene, view = viewer
    system = make_system("png")
    system.reset(scene.arm_q)
    translation = system.step(scene.arm_q, scene.arm_qd, JoystickSample(), 0.01).status.overlays
    view.offer(frame_of(scene.data, translation, view.cue_finder), time.monotonic())
    time.sleep(0.1)
    assert _shown(view) == {"pointing"}
    press = JoystickSample(y=0.5, buttons=frozenset({"mode"}))
    rotation = system.step(scene.arm_q, scene.arm_qd, press, 0.01).status.overlays
    view.offer(frame_of(scene.data, rotation, view.cue_finder), time.monotonic())
    time.sleep(0.1)
    assert _shown(view) == {"pointing", "rotation_goal"}, "the goal shows in rotation mode"
    view.offer(frame_of(scene.data, translation, view.cue_finder), time.monotonic())
    time.sleep(0.1)
    assert _shown(view) == {"pointing"}, "and goes when it ends"


def _shown(view):
    return {name for name, handle in view._overlay_handles.items() if handle.visible}


def test_frames_come_at_the_display_rate_on_control_ticks(viewer):
    scene, view = viewer
    frame = frame_of(scene.data, (), view.cue_finder)

    def frames_offered(ticks):
        offered = []
        for now in ticks:
            if view.wants_frame(now):
                view.offer(frame, now)
                offered.append(now)
        return offered

    control_dt = 0.01  # ticks at 100 Hz, frames asked at 60 Hz
    offered = frames_offered(1000.0 + control_dt * np.arange(300))
    assert len(offered) == pytest.approx(180, abs=1), "60 a second over 3 s, not 50 (every other tick)"
    gaps = np.diff(offered)
    assert gaps.min() == pytest.approx(control_dt), "each on a control tick"
    assert gaps.max() == pytest.approx(2 * control_dt)
    # after 2 s without ticks the missed frames are not made up in a burst
    after_pause = frames_offered(1005.0 + control_dt * np.arange(100))
    assert len(after_pause) == pytest.approx(60, abs=1)


def test_the_cues_are_drawn_where_the_scene_has_them(viewer):
    """The drop line hangs from the pinch to the table top below it; the jaw line crosses
    the pinch, pale while the jaws are empty."""
    scene, view = viewer
    view.offer(frame_of(scene.data, (), view.cue_finder), time.monotonic())
    time.sleep(0.1)
    pinch = scene.data.site_xpos[scene.robot.pinch_site]
    top = scene.model.geom("table_top")
    drop_line, jaw_line = view._cues.drop_line, view._cues.jaw_line
    assert drop_line.visible
    assert view._cues.drop_mark.visible
    np.testing.assert_allclose(
        _world_points(drop_line), [pinch, [*pinch[:2], top.pos[2] + top.size[2]]], atol=1e-6
    )
    assert jaw_line.visible
    np.testing.assert_allclose(_world_points(jaw_line).mean(axis=0), pinch, atol=2e-4)
    assert tuple(jaw_line.colors[0, 0]) == JAW_COLORS[False]


def test_the_cues_follow_a_pinch_that_creeps(viewer):
    """A pinch that moves less than the cues' MOVED_M each frame still moves its lines: the
    lines are moved once the pinch is that far from where they were last sent, not from the
    last frame (they stayed behind a slowly moving gripper, then jumped)."""
    scene, view = viewer
    start = scene.data.site_xpos[scene.robot.pinch_site].copy()
    for _ in range(40):
        scene.data.qpos[scene.robot.arm_qpos[0]] += 5e-5  # about 30 µm of the pinch a frame
        mujoco.mj_kinematics(scene.model, scene.data)
        view._cues.show(frame_of(scene.data, (), view.cue_finder).cues)
    pinch = scene.data.site_xpos[scene.robot.pinch_site]
    assert np.linalg.norm(pinch - start) > 10 * MOVED_M, "the pinch crept on by a millimetre"
    for line in (view._cues.drop_line, view._cues.jaw_line):
        assert np.linalg.norm(np.asarray(line.position) - pinch) <= MOVED_M


def _world_points(line) -> np.ndarray:
    """A line node's two points (2, 3) in the base frame, from its pose and points."""
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, np.asarray(line.wxyz, dtype=float))
    return line.points[0] @ rotation.reshape(3, 3).T + np.asarray(line.position)


def test_the_views_pages_answer_only_at_the_servers_camera():
    """viser's client reads a parameter's first value (Starlette its last) and lets its URL's
    camera win over the server's: a view page is served only to the query the app itself
    makes, any other camera, a name given twice or another option is sent there (307)."""
    with TestClient(create_app(Settings(max_sessions=2)), follow_redirects=False) as client:
        token = client.post("/api/sessions", json={"scene": "rotation", "system": "png"}).json()["token"]
        main, inset = f"/viewer/{token}/", f"/viewer/{token}/inset/"
        above = ABOVE.client_query()
        own = f"websocket=ws://testserver/viewer/{token}"
        redirects = {
            f"{inset}?initialCameraPosition=0,0,-5&{above}": f"{inset}?{above}",
            f"{inset}?{above}&initialCameraFov=0.05": f"{inset}?{above}",
            f"{inset}?{above}&initialCameraNear=0.6&initialCameraFar=3": f"{inset}?{above}",
            f"{inset}?{above}&{above}": f"{inset}?{above}",
            f"{inset}?{above}&fixedDpr=0.5": f"{inset}?{above}",
            f"{main}?initialCameraFov=0.05": main,
            f"{main}?initialCameraNear=0.6&initialCameraFar=3": main,
            f"{main}?initialCameraUp=0,0,-1": main,
            f"{main}?fixedDpr=0.5&fixedDpr=4": main,
            f"{main}?fixedDpr=nan": main,
            f"{main}?fixedDpr=1e-9": main,  # a view of next to no pixels
            f"{main}?fixedDpr=0_8": main,  # Python's float reads 8, the client's parseFloat 0
            f"{main}?fixedDpr=%D9%A8": main,  # an Arabic-Indic 8: NaN to parseFloat
            f"{main}?fixedDpr=%202%20": main,
            f"{main}?showStats": main,
        }
        for asked, to in redirects.items():
            moved = client.get(asked)
            assert (moved.status_code, moved.headers.get("location")) == (307, to), asked
        assert client.get(f"{inset}?{above}&{own}/inset").status_code == 200, "as viser's client reloads it"
        for asked in (main, f"{main}?fixedDpr=0.5", f"{main}?{own}&fixedDpr=0.5"):
            assert client.get(asked).status_code == 200, "the live page's own (web/static/live.js)"


def test_a_session_has_a_few_view_sockets_at_most():
    """Each view socket costs the session's viser server (100 of them halved its
    simulation's speed): one past MAX_VIEWS_PER_SESSION is closed, in words; once one
    closes, another may open."""
    with TestClient(create_app(Settings(max_sessions=2))) as client:
        token = client.post("/api/sessions", json={"scene": "rotation", "system": "png"}).json()["token"]
        with contextlib.ExitStack() as sockets:
            views = [
                sockets.enter_context(
                    client.websocket_connect(f"/viewer/{token}", subprotocols=["viser-v1.1.1"])
                )
                for _ in range(MAX_VIEWS_PER_SESSION)
            ]
            for view in views:
                view.receive_bytes()  # each relays the session's scene
            extra = client.websocket_connect(f"/viewer/{token}/inset", subprotocols=["viser-v1.1.1"])
            with extra as one_more, pytest.raises(WebSocketDisconnect) as closed:
                one_more.receive_bytes()
            assert (closed.value.code, closed.value.reason) == (CLOSE_TOO_MANY_VIEWS, TOO_MANY_VIEWS)
            views[0].close()
            until(lambda: open_views(token) < MAX_VIEWS_PER_SESSION)
            with client.websocket_connect(f"/viewer/{token}", subprotocols=["viser-v1.1.1"]) as again:
                assert again.receive_bytes(), "a place came free"


REPORTS, REPORT_PERIOD_S = 10, 0.1
"""A client's camera reported again and again, so many times this far apart [s]."""


def _message_types(frame: bytes) -> set[str]:
    """The types of viser's messages in one of its frames (viser/infra/_infra.py: the sizes
    of the msgpack, decompressed and compressed, then the zstd-compressed msgpack)."""
    size, compressed = int.from_bytes(frame[:8], "little"), int.from_bytes(frame[8:16], "little")
    packed = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + compressed], max_output_size=size)
    return {message["type"] for message in msgspec.msgpack.decode(packed)["messages"]}


def _answers(socket, kinds, frames=400):
    """The kinds among ``kinds`` in what viser sends over the next ``frames`` frames."""
    seen = set()
    for _ in range(frames):
        seen |= _message_types(socket.receive_bytes()) & set(kinds)
        if seen == set(kinds):
            break
    return seen


def test_a_camera_reported_with_another_lens_or_upside_down_is_corrected():
    """The session's viser server bounds the main view's field of view and up direction as
    well as its pose (server/live/cameras.py): a client told another (by its URL, by hand)
    is set back."""
    scene = make_scene("rotation")
    at_seat = seat(scene.model, scene.data)
    report = REPORT | {"position": at_seat.position, "look_at": at_seat.look_at, "fov": at_seat.fov_rad}
    corrections = {"SetCameraFovMessage", "SetCameraUpDirectionMessage"}
    with TestClient(create_app(Settings(max_sessions=2))) as client:
        token = client.post("/api/sessions", json={"scene": "rotation", "system": "png"}).json()["token"]
        with client.websocket_connect(f"/viewer/{token}", subprotocols=["viser-v1.1.1"]) as socket:
            socket.receive_bytes()  # the scene so far, the initial camera included
            socket.send_bytes(msgspec.msgpack.encode(report))  # at the seat: nothing to correct
            # Reported a few times, as a client reports each change of its camera: viser
            # runs the session's bounds' set-up for a new client on its thread pool, and
            # on a loaded machine one report sent at once was once never corrected (it
            # came first, most likely; an idle scene then sends nothing more to read).
            wrong = report | {"fov": 3.1, "up_direction": [0.0, 0.0, -1.0]}
            for _ in range(REPORTS):
                socket.send_bytes(msgspec.msgpack.encode(wrong))
                time.sleep(REPORT_PERIOD_S)
            assert _answers(socket, corrections) == corrections
