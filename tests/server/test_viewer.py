"""The viser view: nodes made once, only moving bodies sent, relayed through the one public port."""

import time

import mujoco
import numpy as np
import pytest
from fastapi.testclient import TestClient

from controllers import JoystickSample, make_system
from scenes import make_scene
from server.live.scene_meshes import body_meshes
from server.live.viewer import SceneViewer, frame_of
from server.settings import Settings
from server.webapp.app import create_app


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


def test_only_moving_bodies_are_sent(viewer):
    scene, view = viewer
    sent = view._sent_positions.copy()
    view.offer(frame_of(scene.data, ()), time.monotonic())
    time.sleep(0.1)
    assert view.frames_sent == 1
    np.testing.assert_array_equal(view._sent_positions, sent)  # nothing moved
    scene.data.qpos[scene.robot.arm_qpos[0]] += 0.1  # turn joint 1
    mujoco.mj_kinematics(scene.model, scene.data)
    view.offer(frame_of(scene.data, ()), time.monotonic())
    time.sleep(0.1)
    changed = np.flatnonzero(np.abs(view._sent_positions - sent).max(axis=1) > 1e-6)
    assert set(changed) <= set(scene.robot.bodies)
    assert len(changed) > 5


def test_the_page_and_the_relay_serve_the_sessions_view():
    with TestClient(create_app(Settings(max_sessions=2))) as client:
        session = client.post("/api/sessions", json={"scene": "rotation", "system": "png"}).json()
        page = client.get(f"/viewer/{session['token']}/")
        assert page.status_code == 200
        assert "<html" in page.text.lower()
        with client.websocket_connect(
            f"/viewer/{session['token']}/ws", subprotocols=["viser-v1.1.1"]
        ) as socket:
            first = socket.receive_bytes()  # viser's scene messages, from the session's own server
            assert len(first) > 0


def test_overlays_follow_the_control_system(viewer):
    scene, view = viewer
    system = make_system("png")
    system.reset(scene.arm_q)
    translation = system.step(scene.arm_q, scene.arm_qd, JoystickSample(), 0.01).status.overlays
    view.offer(frame_of(scene.data, translation), time.monotonic())
    time.sleep(0.1)
    assert _shown(view) == {"pointing"}
    press = JoystickSample(y=0.5, buttons=frozenset({"mode"}))
    rotation = system.step(scene.arm_q, scene.arm_qd, press, 0.01).status.overlays
    view.offer(frame_of(scene.data, rotation), time.monotonic())
    time.sleep(0.1)
    assert _shown(view) == {"pointing", "rotation_goal"}, "the goal shows in rotation mode"
    view.offer(frame_of(scene.data, translation), time.monotonic())
    time.sleep(0.1)
    assert _shown(view) == {"pointing"}, "and goes when it ends"


def _shown(view):
    return {name for name, handle in view._overlay_handles.items() if handle.visible}


def test_frames_come_at_the_display_rate_on_control_ticks(viewer):
    scene, view = viewer
    frame = frame_of(scene.data, ())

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
