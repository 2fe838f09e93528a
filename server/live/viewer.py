"""The viser view of a live session: the scene's bodies, streamed to the participant.

Each body with something to see becomes one mesh node, sent once; bodies
that look alike (the cereal particles) share one batched node. Bodies welded
to the world never move and are never sent again. The arm's bodies are nested
nodes, each posed in its parent's frame (``_NodeTree``): a moving arm sends one
orientation per link, not a position and an orientation for each of its ten
bodies. Each display frame sends only the poses that changed, inside one
``atomic()`` block, and flushes after it (ARCHITECTURE.md: flushing inside the
block stalls the sender for a frame); while no view is relayed, the control loop
offers none. The view runs in its own thread, woken by the control loop when it
offers a copy of the poses, so a slow viewer costs frames, never physics. Each
frame also carries the cues a person beside the table would have
(server/live/cues.py: the pinch's drop to the surface below, the jaws' closing
line), found in the physics when the frame is made and drawn by
server/live/cue_nodes.py.
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict, deque
from dataclasses import dataclass

import mujoco
import numpy as np
import viser

from controllers import Overlay
from server.live.cameras import bound_views, seat
from server.live.cue_nodes import CueNodes
from server.live.cues import CueFinder, Cues
from server.live.scene_meshes import body_meshes

MOVED_M = 1e-5
"""A node's position that changed less than this since it was last sent, in its
parent's frame, is not sent again; nor its orientation, less than MOVED_QUAT."""
MOVED_QUAT = 1e-5
OVERLAY_COLORS = {"pointing": (40, 90, 240), "rotation_goal": (245, 140, 20)}
ENVIRONMENT_INTENSITY = 0.45
"""The share of viser's environment light (its default "city" map, at 1.0 by default)
kept: at 1.0 the room's light fills in the shadows that viser's default overhead
light casts (the arm's on the table), and they barely show; at this, they read as
shadows and the scene is still lit (screenshots, docs/scenes.md)."""
LATENCY_SAMPLES = 200


@dataclass
class Frame:
    """Body poses (nbody, 3) and (nbody, 4) wxyz, the overlays and the cues, at one
    tick; ``input_changed_at``: when the input this tick acted on last changed [s,
    monotonic]."""

    positions: np.ndarray
    wxyzs: np.ndarray
    overlays: tuple[Overlay, ...]
    cues: Cues
    input_changed_at: float | None = None


class SceneViewer:
    """A viser server on loopback (any free port) showing one scene."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, display_hz: float) -> None:
        self.server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        self.server.scene.set_up_direction("+z")
        self.server.gui.configure_theme(show_share_button=False)  # the panel is hidden: routes/viewer.py
        self.seat = seat(model, data)
        """The main view's start, which its bounds keep it near (server/live/cameras.py)."""
        bound_views(self.server, self.seat)
        self.display_dt_s = 1.0 / display_hz
        self._frame: Frame | None = None
        self._frame_due_s = 0.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._offered = threading.Event()  # a frame waits to be sent
        self.frames_sent = 0
        self._watchers = 0
        self._watched_since = 0.0  # when a view last opened with none open before [s, monotonic]
        self.latencies_s: deque[float] = deque(maxlen=LATENCY_SAMPLES)
        """Input change to the first frame sent that moved something, most recent last."""
        self._latency_pending_since: float | None = None
        self._build(model, data)
        self._thread = threading.Thread(target=self._run, name="viewer", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def watchers(self) -> int:
        """The views relayed to this server now, as the web server counts them (a live
        session's: server/live/messages.py ``Watched``)."""
        return self._watchers

    @watchers.setter
    def watchers(self, views: int) -> None:
        if views and not self._watchers:  # input that changed while none was open is not timed
            self._watched_since = time.monotonic()
            self._latency_pending_since = None
        self._watchers = views

    @property
    def watched(self) -> bool:
        """Whether a view is relayed to this server (:attr:`watchers`). A frame nobody sees
        is not made: a session whose page has closed its view, or never opened one (a bot
        without ``--view``), costs its physics alone. A view that opens is sent the scene
        as it was last sent, then the next frame, which carries every body that moved
        since (a display period later at most)."""
        return self.watchers > 0

    def wants_frame(self, now_s: float) -> bool:
        """Whether a frame is due: display_hz of them a second on average, each on the
        first control tick at or after its due time (a late one is not made up)."""
        return now_s >= self._frame_due_s

    def offer(self, frame: Frame, now_s: float) -> None:
        """The latest poses (from the control loop); only the newest waiting one is sent."""
        with self._lock:
            self._frame = frame
            self._frame_due_s = max(self._frame_due_s, now_s - self.display_dt_s) + self.display_dt_s
        self._offered.set()

    def close(self) -> None:
        self._stop.set()
        self._offered.set()
        self._thread.join(timeout=1.0)
        self.server.stop()

    def _build(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        scene = self.server.scene
        scene.configure_environment_map("city", environment_intensity=ENVIRONMENT_INTENSITY)
        static = model.body_weldid == 0  # welded to the world (mocap bodies have their own weld)
        static &= model.body_mocapid < 0
        groups: dict[bytes, list[int]] = defaultdict(list)
        meshes = {}
        for body_mesh in body_meshes(model):
            meshes[body_mesh.body] = body_mesh.mesh
            groups[body_mesh.key].append(body_mesh.body)
        moving_by_group = [[b for b in bodies if not static[b]] for bodies in groups.values()]
        singles = {group[0] for group in moving_by_group if len(group) == 1}
        batched = {body for group in moving_by_group if len(group) > 1 for body in group}
        self._tree = _NodeTree(model, singles, batched)
        self._singles: dict[int, viser.SceneNodeHandle] = {}
        self._batches: list[tuple[np.ndarray, viser.BatchedGlbHandle]] = []
        for bodies, moved in zip(groups.values(), moving_by_group, strict=True):
            for body in (b for b in bodies if static[b]):
                scene.add_mesh_trimesh(
                    f"/static/{model.body(body).name or body}",
                    meshes[body],
                    position=data.xpos[body],
                    wxyz=data.xquat[body],
                )
            if len(moved) > 1:
                index = np.array(moved)
                handle = scene.add_batched_meshes_trimesh(
                    f"/batches/{model.body(moved[0]).name}",
                    meshes[moved[0]],
                    batched_wxyzs=data.xquat[index],
                    batched_positions=data.xpos[index],
                )
                self._batches.append((index, handle))
        positions, wxyzs = self._tree.poses(data.xpos, data.xquat)
        for body in self._tree.bodies:  # parents first: viser hangs a node under its parent's
            name, mesh = self._tree.names[body], meshes.get(body)
            self._singles[body] = (
                scene.add_mesh_trimesh(name, mesh, position=positions[body], wxyz=wxyzs[body])
                if mesh is not None
                else scene.add_frame(name, show_axes=False, position=positions[body], wxyz=wxyzs[body])
            )
        self._sent_positions, self._sent_wxyzs = positions, wxyzs
        """The poses last sent (nbody rows): a nested node's in its parent's frame, the
        others' (the batches', the nodes that hang from the world) in the world's."""
        self._overlay_handles: dict[str, viser.ArrowsHandle] = {}
        self._latency_measured_for: float | None = None
        self.cue_finder = CueFinder(model)
        """Finds the cues of a frame in this view's scene (see :func:`frame_of`)."""
        self._cues = CueNodes(scene)

    def _run(self) -> None:
        while True:
            self._offered.wait()
            if self._stop.is_set():
                return
            with self._lock:
                frame, self._frame = self._frame, None
                self._offered.clear()
            if frame is not None:
                self._send(frame)

    def _send(self, frame: Frame) -> None:
        positions, wxyzs = self._tree.poses(frame.positions, frame.wxyzs)
        moved_to = np.abs(positions - self._sent_positions).max(axis=1) > MOVED_M
        turned = np.abs(wxyzs - self._sent_wxyzs).max(axis=1) > MOVED_QUAT
        moved = moved_to | turned
        changed_at = frame.input_changed_at
        if changed_at is not None and changed_at != self._latency_measured_for:
            self._latency_measured_for = changed_at
            # an input that changed before the view opened: its wait was for the view, not the frame
            self._latency_pending_since = changed_at if changed_at >= self._watched_since else None
        with self.server.atomic():
            for body, handle in self._singles.items():
                if moved_to[body]:
                    handle.position = positions[body]
                if turned[body]:
                    handle.wxyz = wxyzs[body]
            for index, batch in self._batches:
                if moved[index].any():
                    batch.batched_positions = positions[index]
                    batch.batched_wxyzs = wxyzs[index]
            self._show_overlays(frame.overlays)
            self._cues.show(frame.cues)
        self.server.flush()
        if self._latency_pending_since is not None and moved.any():
            self.latencies_s.append(time.monotonic() - self._latency_pending_since)
            self._latency_pending_since = None
        self._sent_positions[moved_to] = positions[moved_to]
        self._sent_wxyzs[turned] = wxyzs[turned]
        self.frames_sent += 1

    def _show_overlays(self, overlays: tuple[Overlay, ...]) -> None:
        """Each overlay is an arrow built once along +z and then only moved and turned
        (hidden while its system does not show it)."""
        shown = {overlay.name: overlay for overlay in overlays}
        for name, existing in self._overlay_handles.items():
            if name not in shown and existing.visible:
                existing.visible = False
        for name, overlay in shown.items():
            length = float(np.linalg.norm(overlay.vector))
            if length == 0.0:
                continue
            handle = self._overlay_handles.get(name)
            if handle is None:
                handle = self._overlay_handles[name] = self.server.scene.add_arrows(
                    f"/overlays/{name}",
                    points=np.array([[[0.0, 0.0, 0.0], [0.0, 0.0, length]]]),
                    colors=OVERLAY_COLORS.get(name, (200, 200, 200)),
                    shaft_radius=0.004,
                    head_radius=0.01,
                    head_length=0.025,
                )
            turn = np.empty(4)
            mujoco.mju_quatZ2Vec(turn, overlay.vector / length)
            handle.position = overlay.origin
            handle.wxyz = turn
            if not handle.visible:
                handle.visible = True


class _NodeTree:
    """The view's single nodes (the bodies that move and are drawn on their own, and the
    moving bodies they hang from), each named by its path down the bodies that move
    (``/bodies/shoulder_link/half_arm_1_link/...``) and posed in its parent's frame, as
    viser draws a node under its parent's; a body whose parent is the world, or is welded
    to it, hangs from the world. A hinge link's position in its parent's frame never
    changes, nor the gripper's pose in its bracelet's while its fingers are still, so a
    moving arm sends one orientation per link."""

    def __init__(self, model: mujoco.MjModel, drawn: set[int], batched: set[int]) -> None:
        """``drawn``: the bodies drawn on their own; ``batched``: those drawn in a batch,
        which is posed in the world (a drawn body under one hangs from the world)."""
        moving = (model.body_weldid != 0) | (model.body_mocapid >= 0)
        has_node = np.zeros(model.nbody, dtype=bool)
        for body in drawn:  # it, and the moving bodies it hangs from
            while body > 0 and moving[body] and body not in batched and not has_node[body]:
                has_node[body] = True
                body = model.body_parentid[body]
        self.bodies = [int(b) for b in np.flatnonzero(has_node)]
        """The bodies with a node, parents first."""
        self.names: dict[int, str] = {}
        self._nested: list[tuple[int, int]] = []
        """(body, parent) of each node posed in its parent's node's frame."""
        for body in self.bodies:
            parent = int(model.body_parentid[body])
            own = model.body(body).name or str(body)
            self.names[body] = f"{self.names[parent]}/{own}" if has_node[parent] else f"/bodies/{own}"
            if has_node[parent]:
                self._nested.append((body, parent))

    def poses(self, xpos: np.ndarray, xquat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every body's pose as the view sends it (nbody, 3) and (nbody, 4): in its parent's
        frame for a nested node, in the world's for the others, from the world poses."""
        positions, wxyzs = xpos.copy(), xquat.copy()
        inverse_position, inverse_wxyz = np.empty(3), np.empty(4)  # a parent's inverse pose
        for body, parent in self._nested:
            mujoco.mju_negPose(inverse_position, inverse_wxyz, xpos[parent], xquat[parent])
            mujoco.mju_mulPose(
                positions[body], wxyzs[body], inverse_position, inverse_wxyz, xpos[body], xquat[body]
            )
        return positions, wxyzs


def frame_of(
    data: mujoco.MjData,
    overlays: tuple[Overlay, ...],
    cue_finder: CueFinder,
    input_changed_at: float | None = None,
) -> Frame:
    """A copy of the poses in ``data`` and its cues (call it from the thread that steps
    the physics, with the geom poses current)."""
    return Frame(data.xpos.copy(), data.xquat.copy(), overlays, cue_finder.find(data), input_changed_at)
