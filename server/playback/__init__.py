"""Playback of a recorded trial: re-simulated from its seed and logged joystick samples
in a process of its own, shown through a viser server on loopback, with play, pause,
seek and speed (docs/spectate-and-replay.md).

- ``resimulation``: the trial run again, tick by tick, keeping what each tick shows.
- ``clock``: the playhead (play, pause, seek, speed), which never passes what is done.
- ``process``: the web server's handle on a playback's process (server/simprocess).
- ``messages``: what the handle and the process say to each other (controls, the state).
- ``player``: what runs in the process: the re-simulation played, served on its pipe.
- ``registry``: the playbacks of a server, capped, closed when idle.

The web server imports ``process`` and ``registry`` (and through them ``player``'s
code, not what it runs): the simulator and the viewer are imported in the playback's
process (forked from the live sessions' fork server, which has them loaded)."""
