"""The scene as a simulated participant sees it: a local copy of the trial's scene, its
joints set to what the 3D view shows.

The scenes are the project's own (scenes/), so the participant knows what is on the
table and how the arm is built, as one who has seen the tutorial's pictures; where
things are and how the arm stands it learns only from the view (server/bot/view.py).
The arm's bodies come in their parents' frames, each named by its path down the
moving bodies (server/live/viewer.py), and are put back together in the world's; each
body's joints are read back from its pose against its parent's: a hinge's angle, a
slide's travel, a free body's pose. The task policies then observe this copy as
they would the real scene (controllers/policies/policy.py ``Observation``).
"""

from __future__ import annotations

import re

import mujoco
import numpy as np

from controllers.policies import Observation
from scenes import Scene, make_scene
from server.bot.view import View

BODIES = "/bodies/"
BATCHES = "/batches/"
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
ORIGIN = np.zeros(3)


def _rotation(wxyz: np.ndarray) -> np.ndarray:
    matrix = np.empty(9)
    mujoco.mju_quat2Mat(matrix, np.asarray(wxyz, dtype=float))
    return matrix.reshape(3, 3)


class Mirror:
    """A local copy of scene ``name`` that follows a :class:`View`."""

    def __init__(self, name: str) -> None:
        self.scene: Scene = make_scene(name)
        model = self.scene.model
        self._names = {model.body(b).name: b for b in range(model.nbody)}
        self._seen = np.zeros(model.nbody, dtype=bool)
        self._nodes: dict[str, tuple[int, int | None] | None] = {}
        """Each ``/bodies/`` node's body and parent (Mirror._node), once read from its name."""
        self._batches: dict[str, list[int]] = {}
        """Each batch's bodies, by the batch's name (its first body's)."""
        self._kinds = {
            body: [int(model.jnt_type[j]) for j in range(first, first + count)]
            for body, (first, count) in enumerate(zip(model.body_jntadr, model.body_jntnum, strict=True))
            if count
        }
        """Each body with joints: its joints' types."""
        free = [body for body, kinds in self._kinds.items() if kinds == [mujoco.mjtJoint.mjJNT_FREE]]
        self._free = np.array(free, dtype=int)
        """The bodies on a free joint (props, the cereal): their poses are their joints."""
        self._free_qpos = model.jnt_qposadr[model.body_jntadr[self._free]][:, None] + np.arange(7)
        self._jointed = [body for body in self._kinds if body not in free]
        """The bodies on hinges or slides (the arm, the fingers, the cabinet's door)."""

    @property
    def complete(self) -> bool:
        """Whether the view has shown every part of the arm."""
        return bool(all(self._seen[b] for b in self.scene.robot.bodies if b in self._kinds))

    def follow(self, view: View, t_s: float) -> None:
        """Set the copy to the view's latest poses, at the trial's time ``t_s`` [s]."""
        model, data = self.scene.model, self.scene.data
        xpos, xquat = data.xpos.copy(), data.xquat.copy()
        nested: list[tuple[int, int, np.ndarray, np.ndarray]] = []
        for name in view.created | view.positions.keys() | view.wxyzs.keys():
            if name.startswith(BODIES):
                node = self._node(name)
                if node is None:
                    continue
                body, parent = node
                # viser sends no pose for a node still at its default one (at the origin,
                # the identity turn)
                position, wxyz = view.positions.get(name, ORIGIN), view.wxyzs.get(name, IDENTITY)
                if parent is None:
                    xpos[body], xquat[body] = position, wxyz
                else:
                    nested.append((body, parent, position, wxyz))
                self._seen[body] = True
            elif name.startswith(BATCHES) and name in view.positions and name in view.wxyzs:
                position, wxyz = view.positions[name], view.wxyzs[name]  # with the batch's creation
                members = self._batch(name[len(BATCHES) :])
                if len(members) == len(position):
                    xpos[members], xquat[members] = position, wxyz
                    self._seen[members] = True
        for body, parent, position, wxyz in sorted(nested, key=lambda node: node[0]):  # parents first
            mujoco.mju_mulPose(xpos[body], xquat[body], xpos[parent], xquat[parent], position, wxyz)
        seen = self._seen[self._free]
        self.scene.data.qpos[self._free_qpos[seen]] = np.hstack(
            (xpos[self._free[seen]], xquat[self._free[seen]])
        )
        for body in self._jointed:
            if self._seen[body]:
                self._set_joints(body, xpos, xquat)
        data.time = t_s
        mujoco.mj_kinematics(model, data)
        mujoco.mj_tendon(model, data)  # the fingers' closure (Scene.gripper_closed_fraction)

    def _node(self, name: str) -> tuple[int, int | None] | None:
        """The body of a ``/bodies/`` node and the body its pose is in the frame of (None:
        the world's), from its path down the moving bodies; None for a name of no body."""
        if name not in self._nodes:
            *above, own = name[len(BODIES) :].split("/")
            body = self._names.get(own)
            parent = self._names.get(above[-1]) if above else None
            self._nodes[name] = None if body is None or (above and parent is None) else (body, parent)
        return self._nodes[name]

    def observation(self) -> Observation:
        return Observation.of(self.scene)

    def _batch(self, first: str) -> list[int]:
        """The bodies a batch named after its first one holds: those named alike, a
        number after a common stem (``cereal_0`` ... ``cereal_39``), in model order."""
        members = self._batches.get(first)
        if members is None:
            stem = re.sub(r"\d+$", "", first)
            pattern = re.compile(re.escape(stem) + r"\d+")
            members = self._batches[first] = [b for name, b in self._names.items() if pattern.fullmatch(name)]
        return members

    def _set_joints(self, body: int, xpos: np.ndarray, xquat: np.ndarray) -> None:
        model, qpos = self.scene.model, self.scene.data.qpos
        parent = model.body_parentid[body]
        parent_rot = _rotation(xquat[parent])
        rel_pos = parent_rot.T @ (xpos[body] - xpos[parent])
        rel_rot = parent_rot.T @ _rotation(xquat[body])
        rest_rot = _rotation(model.body_quat[body])
        first = model.body_jntadr[body]
        kinds = self._kinds[body]
        if kinds == [mujoco.mjtJoint.mjJNT_HINGE]:
            turn = rest_rot.T @ rel_rot
            vector = np.empty(3)
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, turn.reshape(-1))
            mujoco.mju_quat2Vel(vector, quat, 1.0)
            address = model.jnt_qposadr[first]
            angle = model.qpos0[address] + float(vector @ model.jnt_axis[first])
            # the turn nearest the last one seen (the copy starts at the arm's home):
            # a joint that turns past a half turn is not read as having jumped back
            qpos[address] = angle + 2 * np.pi * round((qpos[address] - angle) / (2 * np.pi))
        elif all(kind == mujoco.mjtJoint.mjJNT_SLIDE for kind in kinds):
            travel = rest_rot.T @ (rel_pos - model.body_pos[body])
            for joint in range(first, first + len(kinds)):
                address = model.jnt_qposadr[joint]
                qpos[address] = model.qpos0[address] + float(travel @ model.jnt_axis[joint])
