"""Live sessions: each a simulation in a process of its own, driven from the web server.

``LiveSession`` (session.py) is the web server's handle on one session's
process (a ``SimProcess``, server/simprocess); ``session_process.py`` is what
runs in it: a ``SessionLoop`` (loop.py) served on its pipe. ``messages.py`` is
what the two say to each other, ``input_window.py`` the input the handle has
not yet sent, ``trial_log.py`` a study trial's log on the pipe, and
``session_options.py`` the checks made before a process starts. Nothing here
imports FastAPI: the web app (server/webapp) composes these with its routes.
"""
