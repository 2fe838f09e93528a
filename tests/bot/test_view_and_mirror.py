"""The simulated participant reads the scene from what a browser's view receives: a real
SceneViewer's websocket, decoded (server/bot/view.py), the joints read back from the
bodies' poses (server/bot/mirror.py)."""

import asyncio

import numpy as np
import pytest
import websockets

from scenes import make_scene
from server.bot.mirror import Mirror
from server.bot.view import SUBPROTOCOL, View, ViewFormatError, decode
from server.live.cues import CueFinder
from server.live.viewer import SceneViewer, frame_of


async def _watch(port: int, view: View, seconds: float) -> None:
    url = f"ws://127.0.0.1:{port}"
    async with websockets.connect(
        url, subprotocols=[websockets.Subprotocol(SUBPROTOCOL)], max_size=None
    ) as socket:
        loop = asyncio.get_running_loop()
        end = loop.time() + seconds
        while loop.time() < end:
            try:
                raw = await asyncio.wait_for(socket.recv(), timeout=max(0.01, end - loop.time()))
            except TimeoutError:
                break
            if isinstance(raw, bytes):
                view.take(raw)


@pytest.mark.parametrize("name", ["banana", "cereal", "cabinet"])
def test_the_joints_read_from_the_view_are_the_scenes(name):
    scene = make_scene(name)
    scene.reset(seed=5)
    rng = np.random.default_rng(1)
    viewer = SceneViewer(scene.model, scene.data, display_hz=60.0)
    try:
        view = View()
        # the arm somewhere else than where the view was built, then the props settled
        scene.place_arm(scene.arm_q + rng.uniform(-0.4, 0.4, 7))
        for _ in range(100):
            scene.step()

        async def watch_while_offered() -> None:
            watching = asyncio.create_task(_watch(viewer.port, view, 3.0))
            await asyncio.sleep(1.0)
            viewer.offer(frame_of(scene.data, (), CueFinder(scene.model)), 1e9)
            await watching

        asyncio.run(watch_while_offered())
    finally:
        viewer.close()
    mirror = Mirror(name)
    mirror.follow(view, float(scene.data.time))
    assert mirror.complete
    np.testing.assert_allclose(mirror.scene.arm_q, scene.arm_q, atol=1e-5)
    pinch = scene.robot.pinch_site
    np.testing.assert_allclose(mirror.scene.site_pos(pinch), scene.site_pos(pinch), atol=1e-5)
    moving = [b for b in range(1, scene.model.nbody) if scene.model.body_jntnum[b]]
    # float32 in batches: a particle's position to a micrometre
    np.testing.assert_allclose(mirror.scene.data.xpos[moving], scene.data.xpos[moving], atol=1e-5)


def test_a_node_made_and_sent_no_pose_is_at_its_default_one():
    """viser sends no pose for a node made at the origin, not turned: the mirror takes a
    node it has seen made for one there, in its parent's frame (a finger shut on its
    gripper), not for one it has not seen."""
    mirror = Mirror("banana")
    model = mirror.scene.model
    chain = "/bodies/" + "/".join(model.body(b).name for b in range(3, 11))  # shoulder to gripper
    left = model.body("finger_left").id
    mirror.follow(View(created={f"{chain}/finger_left"}), 0.0)
    assert mirror._seen[left]
    assert not mirror._seen[model.body("finger_right").id]
    gripper = model.body("gripper_base").id
    np.testing.assert_allclose(mirror.scene.data.xpos[left], mirror.scene.data.xpos[gripper], atol=1e-12)
    assert not mirror.complete, "the arm's links were not shown"


@pytest.mark.parametrize(
    "raw",
    [b"", b"\x00" * 15, (10).to_bytes(8, "little") + (99).to_bytes(8, "little") + b"xx", b"\x05" * 40],
    ids=["empty", "short", "sizes", "garbage"],
)
def test_what_is_not_a_viser_message_is_refused(raw):
    with pytest.raises(ViewFormatError):
        decode(raw)
