"""Imported by the fork server (server/simprocess/fork_server.py): every scene compiled
and its bodies' meshes made (server/live/scene_meshes.py) before any session forks, so
a session's view finds them made (making them was 85 ms of a cereal session's 0.19 s
start, in one process's profile; through the server, sessions now start in about 95 ms,
not 140: benchmarks/live_sessions.py) and every session shares their memory with the
fork server."""

from scenes import SCENE_NAMES, make_scene
from server.live.scene_meshes import body_meshes

for _name in SCENE_NAMES:
    body_meshes(make_scene(_name).model)
