"""Simulation processes: a simulation in a process of its own, and the web server's handle on it.

A live session (server/live) and a replay (server/playback) each run their simulation
and their viser view in a process forked from one fork server, and talk to it over a
pipe. This package is what they share; each defines only its own messages and what
its process does with them.

- ``fork_server``: where every such process is started from, and what it has imported.
- ``messages``: the messages every kind sends (Ready, Refused, Failed, Close) and the
  numbered request and reply.
- ``handle``: the web server's handle (``SimProcess``): start, send, ask, close; the
  process found crashed or hung.
- ``child``: the process's side: its main function and the loop that serves its pipe
  (``run``, with a ``Simulation``: the kind's own step).

Nothing here imports the simulator: the web server imports the handle, and the
simulator is imported in the process (the fork server has it loaded)."""
